"""The in-process floor of a lockstep step: what rclpy charges per publish and per delivery.

    python benchmarks/delivery_floor.py [--messages 4000] [--graph-n 6 12 24 48] [--out FILE]

With every node in one process (`--nodes-per-process all`) a lockstep step crosses no
process boundary, so the ping-pong round trip (benchmarks/pingpong.py) is no bound for
it. What bounds it is the work rclpy and Fast DDS do per message: one publish of
serialized bytes and one raw callback per subscription, with callbacks that do nothing.
That is measured here in one process with the EventsExecutor, the project's QoS and a
message of the consensus topic's size: c(S), the seconds per message of a publisher
whose messages go to S subscriptions in other nodes (the first one's callback publishes
the next message, as a lockstep node answers its inputs). A step of a mission then costs
at least the sum of c(S_t) over the topics t published in a step, S_t being the
subscriptions on t (uav_sim.core.plan). The same run steps each mission all in one process
with intra-process delivery off (every message through Fast DDS, what the floor bounds) and
on (the default: the nodes hand their messages over directly, uav_sim.ros.transport.intra_process,
which the floor does not bound), so the three can be compared side by side.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import date
from pathlib import Path
from typing import TYPE_CHECKING

from report_io import publish

if TYPE_CHECKING:
    from uav_sim.config.scenario import Scenario


def seconds_per_message(fanout: int, messages: int) -> float:
    """Wall seconds per message of a chain of `messages` publishes, each to `fanout` raw
    subscriptions in other nodes of the same process (rclpy must be initialised)."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.serialization import serialize_message
    from rclpy.task import Future
    from sensor_msgs.msg import JointState

    from uav_sim.ros.transport.qos_profiles import profile_for

    qos = profile_for("/uav_1/consensus", messages)
    msg = JointState()
    msg.header.frame_id = "uav_1"
    msg.name = [f"q{i}" for i in range(6)]
    msg.position, msg.velocity = [0.0] * 6, [0.0] * 6
    data = serialize_message(msg)
    ex = EventsExecutor()
    source = rclpy.create_node("source")
    pub = source.create_publisher(JointState, "/floor", qos)
    nodes = [source]
    done = Future()
    counts = [0] * fanout

    def first(_: bytes) -> None:
        counts[0] += 1
        if counts[0] < messages:
            pub.publish(data)
        elif all(c >= messages for c in counts):
            done.set_result(True)

    def other(_: bytes, j: int) -> None:
        counts[j] += 1
        if counts[j] >= messages and all(c >= messages for c in counts):
            done.set_result(True)

    for j in range(fanout):
        node = rclpy.create_node(f"sink_{j}")
        callback = first if j == 0 else (lambda d, j=j: other(d, j))
        node.create_subscription(JointState, "/floor", callback, qos, raw=True)
        nodes.append(node)
    for node in nodes:
        ex.add_node(node)
    deadline = time.monotonic() + 10
    while pub.get_subscription_count() < fanout and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    t0 = time.perf_counter()
    pub.publish(data)
    while not done.done():
        ex.spin_until_future_complete(done, timeout_sec=1.0)
    wall = time.perf_counter() - t0
    ex.shutdown()
    for node in nodes:
        node.destroy_node()
    return wall / messages


def per_message_costs(fanouts: set[int], messages: int, repeat: int = 3) -> dict[int, float]:
    """Fan-out S -> median seconds per message of `repeat` chains, on a free domain."""
    import rclpy
    from domain_coordinator import domain_id

    with domain_id() as domain:
        os.environ["ROS_DOMAIN_ID"], os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = str(domain), "LOCALHOST"
        rclpy.init()
        try:
            seconds_per_message(1, 500)  # warm-up: type support, first allocations
            return {s: statistics.median(seconds_per_message(s, messages) for _ in range(repeat))
                    for s in sorted(fanouts)}
        finally:
            rclpy.try_shutdown()


def step_fanouts(s: Scenario) -> list[int]:
    """Subscriptions on each topic published in a lockstep step (the formation view and
    diagnostics, every 10th and 100th step, and the recorder's progress left out)."""
    from uav_msgs_py.topics import DIAGNOSTICS, MARKERS
    from uav_sim.core.plan import expected_subscribers, mission_plan, topic_types

    subs = expected_subscribers(mission_plan(s, "lockstep"))
    return [subs[t] for t in topic_types(s, "lockstep") if t not in (MARKERS, DIAGNOSTICS)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=4000, help="messages per fan-out and run")
    ap.add_argument("--graph-n", type=int, nargs="+", default=[6, 12, 24, 48])
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from scale import ALL_DDS, _run, scenario_file
    from uav_sim.config.variants import load_variant

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        missions = {n: load_variant(scenario_file(n, Path(tmp)), "ref_pd")[0] for n in args.graph_n}
        fanouts = {n: step_fanouts(s) for n, s in missions.items()}
        cost = per_message_costs({f for fs in fanouts.values() for f in fs}, args.messages)
        lines = [f"# In-process floor of a lockstep step ({date.today().isoformat()})", "",
                 f"Command: `python benchmarks/delivery_floor.py`; {platform.machine()}, "
                 f"Python {platform.python_version()}, EventsExecutor.", "",
                 "c(S): microseconds per message, one publish to S raw subscriptions that do nothing, "
                 f"in one process (median of 3 chains of {args.messages:,}):", "",
                 "| S | " + " | ".join(str(f) for f in cost) + " |", "|---|" + "---|" * len(cost),
                 "| c(S) (us) | " + " | ".join(f"{c * 1e6:.1f}" for c in cost.values()) + " |", "",
                 "| N | topics published a step | subscriptions served a step | floor: sum of c(S) (ms) "
                 "| measured, all in one process, via DDS (ms per step) | measured / floor "
                 "| measured, intra-process (ms per step) |", "|---|---|---|---|---|---|---|"]
        figures = {"us_per_message": {str(f): c * 1e6 for f, c in cost.items()}, "steps": {}}
        for n, s in missions.items():
            floor = sum(cost[f] for f in fanouts[n])
            measured = _run(s, "lockstep", ALL_DDS)["timing"]["stepping_wall_s"] / s.steps
            intra = _run(s, "lockstep", "all")["timing"]["stepping_wall_s"] / s.steps
            lines.append(f"| {n} | {len(fanouts[n])} | {sum(fanouts[n])} | {floor * 1e3:.2f} | "
                         f"{measured * 1e3:.2f} | {measured / floor:.2f}x | {intra * 1e3:.2f} |")
            figures["steps"][str(n)] = {"floor_ms": floor * 1e3, "measured_ms": measured * 1e3,
                                        "intra_ms": intra * 1e3}
    lines += ["", f"{time.perf_counter() - t0:.0f} s in all. A 10 ms step is real time at dt = 0.01 s."]
    publish("\n".join(lines), args.out, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
