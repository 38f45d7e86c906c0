"""The DDS floor of a lockstep step: a bare rclpy ping-pong between two processes.

    python benchmarks/pingpong.py [--round-trips 2000] [--executor events|single]

A lockstep step is at least one round trip (the clock's tick out, a node's state back), so
the graph can never step faster than this. Both sides use the project's QoS and a
JointState of the consensus message's size, on a free domain with localhost discovery;
the responder echoes every ping from its own executor, as a mission node would.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import textwrap
import time

RESPONDER = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from uav_sim.ros.transport.qos_profiles import profile_for

    rclpy.init()
    node = rclpy.create_node("pong")
    qos = profile_for("/uav_1/consensus")
    pub = node.create_publisher(JointState, "/pong", qos)
    node.create_subscription(JointState, "/ping", pub.publish, qos)
    if sys.argv[1] == "events":
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("ready", flush=True)
    while rclpy.ok():
        ex.spin_once(timeout_sec=0.1)
""")


def round_trips(n: int = 2000, executor: str = "events", warmup: int = 200) -> list[float]:
    """Seconds per round trip, n of them, after `warmup` unmeasured ones."""
    import rclpy
    from domain_coordinator import domain_id
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from uav_sim.ros.transport.qos_profiles import profile_for

    with domain_id() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        proc = subprocess.Popen([sys.executable, "-c", RESPONDER, executor], env=env, stdout=subprocess.PIPE,
                                text=True, start_new_session=True)
        previous = os.environ.get("ROS_DOMAIN_ID")
        os.environ["ROS_DOMAIN_ID"], os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = str(domain), "LOCALHOST"
        try:
            proc.stdout.readline()
            rclpy.init()
            node = rclpy.create_node("ping")
            qos = profile_for("/uav_1/consensus")
            got: list[float] = []
            pub = node.create_publisher(JointState, "/ping", qos)
            node.create_subscription(JointState, "/pong", lambda m: got.append(time.perf_counter()), qos)
            if executor == "events":
                from rclpy.experimental import EventsExecutor
                ex = EventsExecutor()
            else:
                ex = SingleThreadedExecutor()
            ex.add_node(node)
            deadline = time.monotonic() + 30
            while (pub.get_subscription_count() < 1 or node.count_publishers("/pong") < 1) and \
                    time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.05)
            msg = JointState()
            msg.name = [f"q{i}" for i in range(6)]
            msg.position, msg.velocity, msg.effort = [0.0] * 6, [0.0] * 6, [0.0] * 6
            out = []
            for i in range(warmup + n):
                before = len(got)
                t0 = time.perf_counter()
                pub.publish(msg)
                while len(got) == before:
                    ex.spin_once(timeout_sec=1.0)
                if i >= warmup:
                    out.append(got[-1] - t0)
            ex.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
            return out
        finally:
            proc.kill()
            proc.wait()
            if previous is None:
                os.environ.pop("ROS_DOMAIN_ID", None)
            else:
                os.environ["ROS_DOMAIN_ID"] = previous


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--round-trips", type=int, default=2000)
    ap.add_argument("--executor", choices=("events", "single"), default="events")
    args = ap.parse_args()
    rt = round_trips(args.round_trips, args.executor)
    med = statistics.median(rt)
    print(f"{args.executor}: median round trip {med * 1e6:.0f} us ({1 / med:.0f} round trips/s), "
          f"p99 {sorted(rt)[int(0.99 * len(rt))] * 1e6:.0f} us over {len(rt)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
