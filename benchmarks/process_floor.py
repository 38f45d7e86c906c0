"""The floor of the one-process-per-UAV layout: its processes, topics and messages, doing nothing else.

    python benchmarks/process_floor.py [--n 6 12 24] [--no-mission] [--out benchmarks/results/process_floor.md]

For each N the mission's lockstep plan (uav_sim.core.plan.mission_plan) is laid out as
`--nodes-per-process 1` lays it out: one process per UAV node, one for the virtual leader,
one for the clock, one for the recorder and the formation view. Each process makes the
plan's publishers and raw subscriptions with the project's QoS (qos_profiles.profile_for),
through the project's transport (intra_process.raw_publisher / raw_subscription, so a
subscription takes its backlog as the mission's do), on the EventsExecutor, and waits until
every publisher has matched the subscribers the plan gives it. The callbacks do nothing,
except that:
- a UAV node and the leader publish their step's messages when they hear /clock k
  (serialized as the nodes serialize them: same types, same sizes), their diagnostics on
  the nodes' schedule;
- the recorder's formation view publishes a marker array every MARKER_EVERY steps;
- the clock publishes /clock k + 1 once it has heard step k of every topic the mission's
  clock watches (every /uav_i/state and /leader/reference).
No node computes or checks anything, and there is no recorder back-pressure. So the
stepping time here is what Fast DDS and rclpy charge for the mission's traffic alone, and
the CPU a step of each process is the least that layout can cost. The same N is then
flown as a real lockstep mission with `--nodes-per-process 1` (benchmarks/scale.py's
runner), and the two are put side by side: stepping time and CPU a step per process.
CPU is each process's utime + stime (/proc) from the clock's first /clock to its last.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from datetime import date
from pathlib import Path

from report_io import publish

ROOT = Path(__file__).resolve().parents[1]
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def _payloads(name: str, role: str, n: int) -> dict[str, bytearray]:
    """The messages a node publishes a step, serialized as the mission's nodes do (stamp 0)."""
    import numpy as np

    from uav_msgs_py import cdr
    from uav_msgs_py.markers import FormationMarkersWriter
    from uav_msgs_py.topics import (
        CORRECTION_NAMES,
        DIAGNOSTICS,
        LEADER_CORRECTION,
        LEADER_DESIRED,
        LEADER_REFERENCE,
        MARKERS,
        WORLD_FRAME,
        XI_NAMES,
        ZETA_NAMES,
    )

    z6 = np.zeros(6)
    diag = cdr.encode_diagnostics(0, name, 0, "ok", [(f"key_{i}", "0") for i in range(12)])
    if role == "uav":
        return {f"/{name}/state": cdr.OdometryWriter(name).encode(0, np.zeros(12)),
                f"/{name}/consensus": cdr.VectorWriter(name, XI_NAMES, (6, 6, 6)).encode(0, z6, z6, z6),
                f"/{name}/maxdist": cdr.VectorWriter(name, ZETA_NAMES, (6, 0, 0)).encode(0, z6),
                f"/{name}/desired": cdr.PointWriter(name).encode(0, np.zeros(3)), DIAGNOSTICS: diag}
    if role == "leader":
        vec = cdr.VectorWriter(name, XI_NAMES, (6, 6, 6)).encode(0, z6, z6, z6)
        corr = cdr.VectorWriter(name, CORRECTION_NAMES, (7, 7, 0)).encode(0, np.zeros(7), np.zeros(7))
        return {LEADER_DESIRED: vec, LEADER_CORRECTION: corr, LEADER_REFERENCE: vec, DIAGNOSTICS: diag}
    if role == "view":
        pairs = [(i, i + 1) for i in range(n - 1)]
        return {MARKERS: FormationMarkersWriter(n, pairs, WORLD_FRAME).encode(0, np.zeros((n, 3)), np.zeros((n, 3)),
                                                                               np.zeros(6))}
    return {}


class _Node:
    """One node of the floor: the plan's endpoints, and what it publishes on a step."""

    def __init__(self, ctx, plan, s, expected, on_step) -> None:
        import rclpy

        from uav_msgs_py.topics import DIAGNOSTICS, all_topics, diagnostics_phase, diagnostics_step
        from uav_sim.ros.transport.intra_process import raw_publisher, raw_subscription
        from uav_sim.ros.transport.message_types import message_class
        from uav_sim.ros.transport.qos_profiles import profile_for

        types = all_topics(s.n, True)
        self.node = rclpy.create_node(plan.name, context=ctx)
        self.payloads = {t: bytearray(d) for t, d in _payloads(plan.name, plan.role, s.n).items()}
        self.pubs = {t: raw_publisher(self.node, message_class(types[t]), t, profile_for(t, s.steps))
                     for t in plan.publishes if t in self.payloads or t == "/clock"}
        self.expected = {t: expected.get(t, 0) for t in self.pubs}
        self.subs = [raw_subscription(self.node, message_class(types[t]), t,
                                      lambda data, t=t: on_step(self, t, data), profile_for(t, s.steps))
                     for t in plan.subscribes]
        self.diag_phase, self.steps, self.dt_ns = diagnostics_phase(plan.name), s.steps, round(s.dt * 1e9)
        self._diag, self._due = DIAGNOSTICS, diagnostics_step

    def matched(self) -> bool:
        return all(p.get_subscription_count() >= self.expected[t] for t, p in self.pubs.items())

    def publish_step(self, k: int) -> None:
        from uav_msgs_py.cdr import pack_stamp

        for t, buf in self.payloads.items():
            if t == self._diag and not self._due(k, self.steps, self.diag_phase):
                continue
            pack_stamp(buf, 8 if t.endswith("markers") else 4, k * self.dt_ns)
            self.pubs[t].publish(bytes(buf))


def child(spec: dict) -> None:
    """One process of the floor (spec: scenario, node names, domain); prints READY, then DONE."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from uav_msgs_py.cdr import encode_clock, stamp_ns
    from uav_msgs_py.topics import CLOCK, LEADER_REFERENCE, MARKER_EVERY
    from uav_sim.config.scenario import load_scenario
    from uav_sim.core.plan import expected_subscribers, mission_plan

    s = load_scenario(spec["scenario"])
    plan = {p.name: p for p in mission_plan(s, "lockstep")}
    expected = expected_subscribers(list(plan.values()))
    dt_ns, heard, state = round(s.dt * 1e9), {}, {"done": threading.Event(), "t0": None}
    watched = 1 + sum(1 for p in plan.values() if p.role == "uav")

    def on_step(node: _Node, topic: str, data: bytes) -> None:
        role = plan[node.node.get_name()].role
        if role in ("uav", "leader") and topic == CLOCK:
            node.publish_step(stamp_ns(data) // dt_ns)
        elif role == "clock":
            k = stamp_ns(data) // dt_ns
            heard[k] = heard.get(k, 0) + 1
            if heard[k] == watched:
                del heard[k]
                if k == s.steps:
                    print(f"DONE {time.perf_counter() - state['t0']:.6f}", flush=True)
                    state["done"].set()
                else:
                    node.pubs[CLOCK].publish(encode_clock((k + 1) * dt_ns))
        elif role == "recorder" and topic == LEADER_REFERENCE and view is not None:
            k = stamp_ns(data) // dt_ns
            if k % MARKER_EVERY == 0:
                view.publish_step(k)

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=spec["domain"])
    nodes = [_Node(ctx, plan[name], s, expected, on_step) for name in spec["nodes"]]
    view = next((n for n in nodes if plan[n.node.get_name()].role == "view"), None)
    executor = EventsExecutor(context=ctx)
    for n in nodes:
        executor.add_node(n.node)
    clock = next((n for n in nodes if plan[n.node.get_name()].role == "clock"), None)
    while not all(n.matched() for n in nodes):
        executor.spin_once(timeout_sec=0.05)
    print("READY", flush=True)
    if clock is not None:
        sys.stdin.readline()  # GO
        state["t0"] = time.perf_counter()
        clock.pubs[CLOCK].publish(encode_clock(0))
    while not state["done"].is_set():
        executor.spin_once(timeout_sec=0.1)
        if clock is None and not sys.stdin.closed and _stdin_closed():
            break


def _stdin_closed() -> bool:
    import select

    ready, _, _ = select.select([sys.stdin], [], [], 0)
    return bool(ready) and sys.stdin.read(1) == ""


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * TICK_S  # utime, stime


def floor_run(scenario: Path, domain: int) -> dict:
    """Stepping seconds and each process's CPU ms a step (process -> nodes) of the floor."""
    from uav_sim.config.scenario import load_scenario
    from uav_sim.core.plan import mission_plan

    s = load_scenario(scenario)
    plan = mission_plan(s, "lockstep")
    groups = [[p.name] for p in plan if p.role in ("uav", "leader", "clock")]
    groups.append([p.name for p in plan if p.role in ("recorder", "view")])
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    procs = [subprocess.Popen([sys.executable, __file__, "--child",
                               json.dumps({"scenario": str(scenario), "nodes": g, "domain": domain})],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env) for g in groups]
    try:
        for p in procs:
            if p.stdout.readline().strip() != "READY":
                raise RuntimeError(f"floor process {p.args[-1]} did not get ready")
        clock = procs[[g[0] for g in groups].index("clock")]
        before = [_cpu_s(p.pid) for p in procs]
        clock.stdin.write("GO\n")
        clock.stdin.flush()
        line = clock.stdout.readline().split()
        after = [_cpu_s(p.pid) for p in procs]
        if not line or line[0] != "DONE":
            raise RuntimeError("the floor's clock did not finish")
        return {"stepping_s": float(line[1]), "steps": s.steps,
                "cpu_ms": {"+".join(g): 1e3 * (a - b) / s.steps for g, a, b in zip(groups, after, before, strict=True)}}
    finally:
        for p in procs:
            p.stdin.close()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def mission_run(scenario: Path) -> dict:
    """The same N flown for real, --nodes-per-process 1 (lockstep): stepping seconds, CPU ms a step."""
    from scale import _run
    from uav_sim.app.graph import cpu_per_step
    from uav_sim.config.variants import load_variant

    s, _ = load_variant(scenario, "ref_pd")
    out = _run(s, "lockstep", 1)
    return {"stepping_s": out["timing"]["stepping_wall_s"], "steps": s.steps,
            "cpu_ms": cpu_per_step(out["reports"], s.steps) or {}}


def _split(cpu: dict[str, float]) -> dict[str, float | None]:
    uav = [v for k, v in cpu.items() if k.startswith("uav_")]
    pick = {"leader": "virtual_leader", "clock": "clock"}
    out = {"uav_median": statistics.median(uav) if uav else None, "uav_max": max(uav) if uav else None}
    for label, name in pick.items():
        out[label] = next((v for k, v in cpu.items() if k == name), None)
    out["recorder"] = next((v for k, v in cpu.items() if "recorder" in k), None)
    out["total"] = sum(cpu.values())
    return out


def _row(n: int, what: str, r: dict, floor_s: float) -> str:
    c = _split(r["cpu_ms"])

    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.3f}"
    step_ms = 1e3 * r["stepping_s"] / r["steps"]
    return (f"| {n} | {what} | {r['stepping_s']:.2f} | {r['steps'] * 0.01 / r['stepping_s']:.1f}x | {step_ms:.2f} "
            f"| {r['stepping_s'] / floor_s:.2f}x | {f(c['uav_median'])} ({f(c['uav_max'])}) | {f(c['leader'])} "
            f"| {f(c['clock'])} | {f(c['recorder'])} | {f(c['total'])} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[6, 12, 24])
    ap.add_argument("--no-mission", action="store_true", help="the floor alone")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--out")
    args = ap.parse_args()
    if args.child:
        child(json.loads(args.child))
        return 0
    from domain_coordinator import domain_id
    from tqdm import tqdm

    from scale import scenario_file

    rows = ["| N | run | stepping (s) | real-time factor | ms a step | stepping / floor | UAV node CPU ms a step, "
            "median (max) | leader | clock | recorder + view | all processes |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    figures: dict = {}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, domain_id() as domain:
        for n in tqdm(args.n, desc="floor", unit="N"):
            scenario = scenario_file(n, Path(tmp))
            floor = floor_run(scenario, domain)
            rows.append(_row(n, "floor", floor, floor["stepping_s"]))
            figures[str(n)] = {"floor": floor}
            if not args.no_mission:
                mission = mission_run(scenario)
                rows.append(_row(n, "mission", mission, floor["stepping_s"]))
                figures[str(n)]["mission"] = mission
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=ROOT).stdout.strip()
    text = "\n".join([
        f"# Floor of the one-process-per-UAV layout ({date.today().isoformat()})", "",
        f"Command: `python benchmarks/process_floor.py --n {' '.join(map(str, args.n))}`; commit {commit}; "
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, EventsExecutor, "
        "lockstep, every node in a process of its own (the recorder with the formation view). "
        "Floor: the mission's processes, endpoints, QoS and messages with callbacks that do nothing "
        "(module docstring); mission: `uav-formation run --mode lockstep --nodes-per-process 1`, ref_pd. "
        "CPU: utime + stime of each process from the first /clock to the last, over the steps. "
        "N = 6 is the paper scenario, N > 6 the random-graph grids of benchmarks/scale.py.", "",
        *rows, "", f"{time.perf_counter() - t0:.0f} s in all. A 10 ms step is real time at dt = 0.01 s."])
    publish(text, args.out, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
