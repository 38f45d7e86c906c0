"""What one executor wake-up costs with many nodes in a process: why realtime mode misses
its periods with rclpy's SingleThreadedExecutor and every node in one process.

    python benchmarks/executor_wakeup.py [--nodes 1 7 28] [--seconds 5] [--out FILE]

Each node has the endpoints of a UAV node of a mission (8 raw subscriptions, 8
publishers, rclpy's parameter services); one 100 Hz timer is the only thing that fires.
The process spins for a while with each executor and reports how many timer calls it
managed and the process CPU per call. Each executor runs in a process of its own, on a
free domain with localhost discovery.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import textwrap
import time
from datetime import date
from pathlib import Path

PROBE = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    n_nodes, kind, seconds = int(sys.argv[1]), sys.argv[2], float(sys.argv[3])
    rclpy.init()
    nodes = [rclpy.create_node(f"wakeup_{i}") for i in range(n_nodes)]
    for i, node in enumerate(nodes):
        for t in range(8):
            node.create_subscription(Clock, f"/in_{i}_{t}", lambda data: None, 10, raw=True)
            node.create_publisher(Clock, f"/out_{i}_{t}", 10)
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    for node in nodes:
        ex.add_node(node)
    calls = []
    nodes[0].create_timer(0.01, lambda: calls.append(1))
    t0, c0 = time.monotonic(), time.process_time()
    while time.monotonic() - t0 < seconds:
        ex.spin_once(timeout_sec=0.02)
    cpu = time.process_time() - c0
    print(json.dumps({"calls": len(calls), "cpu_s": cpu, "wall_s": time.monotonic() - t0}))
""")


def wakeup(n_nodes: int, executor: str, seconds: float) -> dict:
    from domain_coordinator import domain_id

    with domain_id() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        out = subprocess.run([sys.executable, "-c", PROBE, str(n_nodes), executor, str(seconds)], env=env,
                             capture_output=True, text=True, timeout=seconds + 120, start_new_session=True)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, nargs="+", default=[1, 7, 28])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    t0 = time.perf_counter()
    lines = [f"# Executor wake-up cost ({date.today().isoformat()})", "",
             f"Command: `python benchmarks/executor_wakeup.py`; {platform.machine()}, Python "
             f"{platform.python_version()}. Nodes with a UAV node's endpoints (8 raw subscriptions, 8 "
             f"publishers, the parameter services) in one process; one 100 Hz timer; {args.seconds:.0f} s of "
             "spin_once each.", "",
             "| nodes | executor | timer calls (of the 100 Hz due) | process CPU per call (ms) |",
             "|---|---|---|---|"]
    for n in args.nodes:
        for executor in ("single", "events"):
            r = wakeup(n, executor, args.seconds)
            due = int(r["wall_s"] * 100)
            lines.append(f"| {n} | {executor} | {r['calls']} of {due} | {r['cpu_s'] / max(r['calls'], 1) * 1e3:.2f} |")
            print(lines[-1], flush=True)
    lines += ["", f"{time.perf_counter() - t0:.0f} s in all. The SingleThreadedExecutor rebuilds its wait set "
              "from every entity of every node at each wake-up, in Python; the EventsExecutor's loop is C++."]
    text = "\n".join(lines) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
