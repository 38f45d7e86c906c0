"""Exercise uav_sim.ros.transport.intra_process with real rclpy and Fast DDS; prints one JSON line.

    python test/intra_process_probe.py events|single

Run by test_intra_process.py in a process of its own (its own ROS_DOMAIN_ID, localhost
discovery). A second rclpy context in this process stands for another process: its
participant is a different DDS participant, which the bus cannot see into.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from uav_msgs_py import cdr
from uav_sim.ros.transport import intra_process

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def wait_for(cond, spin, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        spin()
    return cond()


def main() -> int:
    kind = sys.argv[1]
    rclpy.init()
    bus = intra_process.enable(budget_s=0.0)  # every 32 deliveries back to the executor
    a, b = rclpy.create_node("probe_a"), rclpy.create_node("probe_b")
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    ex.add_node(a)
    ex.add_node(b)

    def spin() -> None:
        ex.spin_once(timeout_sec=0.01)

    out: dict = {}
    got: list[int] = []
    inside = [False]
    nested = [0]  # deliveries that ran inside another callback
    pub = intra_process.raw_publisher(a, Clock, "/t", QOS)
    pub_u = intra_process.raw_publisher(b, Clock, "/u", QOS)
    chain: list[int] = []

    def on_t(data: bytes) -> None:
        nested[0] += inside[0]
        inside[0] = True
        k = cdr.stamp_ns(data)
        got.append(k)
        if 5000 <= k < 5499:  # a chain: each message makes the next
            pub.publish(cdr.encode_clock(k + 1))
        pub_u.publish(data)
        inside[0] = False

    def on_u(data: bytes) -> None:
        nested[0] += inside[0]
        chain.append(cdr.stamp_ns(data))

    intra_process.raw_subscription(b, Clock, "/t", on_t, QOS)
    intra_process.raw_subscription(a, Clock, "/u", on_u, QOS)
    out["matched"] = wait_for(lambda: pub.get_subscription_count() == 1, spin)

    # 1: only same-process readers: handed over in order, nothing written to DDS
    for k in range(100):
        pub.publish(cdr.encode_clock(k))
    for _ in range(20):
        spin()
    out["local"] = {"got": got[:], "u": chain[:], "written": bus.written, "nested": nested[0]}

    # 2: hold() keeps the deliveries until its block ends
    with bus.hold():
        pub.publish(cdr.encode_clock(100))
        out["held_inside"] = len(got)
    out["held_after"] = len(got)

    # 3: a reader in another participant: everything goes over DDS, to it and to ours, once
    ctx = Context()
    rclpy.init(context=ctx)
    other = rclpy.create_node("probe_other", context=ctx)
    ex_other = SingleThreadedExecutor(context=ctx)
    ex_other.add_node(other)
    remote: list[int] = []
    other.create_subscription(Clock, "/t", lambda d: remote.append(cdr.stamp_ns(d)), QOS, raw=True)
    foreign = other.create_publisher(Clock, "/t", QOS)
    stop = threading.Event()
    thread = threading.Thread(target=lambda: [ex_other.spin_once(timeout_sec=0.01) for _ in iter(stop.is_set, True)])
    thread.start()
    try:
        out["remote_matched"] = wait_for(lambda: pub.get_subscription_count() == 2, spin)
        wait_for(lambda: foreign.get_subscription_count() == 2, spin)  # ours and the other's
        del got[:]
        handed_over = bus.delivered
        for k in range(200, 300):
            pub.publish(cdr.encode_clock(k))
        wait_for(lambda: len(remote) >= 100 and len(got) >= 100, spin)
        # the /u publishes of on_t are queued and handed over by the bus's drain timer, which
        # the executor may run after the last /t message: wait for it, not for a number of spins
        wait_for(lambda: bus.delivered - handed_over >= 100, spin)
        for _ in range(20):
            spin()
        out["remote"] = {"remote": remote[:], "got": got[:], "written": bus.written,
                         "handed_over": bus.delivered - handed_over}  # /t went by DDS; /u has no remote reader
        # 4: a publisher of another participant is heard as before
        del got[:]
        for k in range(1000, 1010):
            foreign.publish(cdr.encode_clock(k))
        wait_for(lambda: len(got) >= 10, spin)
        for _ in range(20):
            spin()
        out["foreign"] = sorted(got)
    finally:
        stop.set()
        thread.join()
        other.destroy_node()
        rclpy.shutdown(context=ctx)

    # 5: a chain of 500 hand-overs on a zero budget goes back to the executor and on (once the
    # bus has seen the other reader go: the worker refreshes the matched counts every REFRESH_S)
    out["remote_gone"] = wait_for(lambda: pub.get_subscription_count() == 1, spin)
    del got[:]
    resumes = bus.resumes
    pub.publish(cdr.encode_clock(5000))
    wait_for(lambda: len(got) >= 500, spin)
    out["chain"] = {"got": got[:], "resumes": bus.resumes - resumes, "nested": nested[0]}
    print(json.dumps(out))
    ex.shutdown()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
