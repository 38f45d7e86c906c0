"""Live injection into a lockstep mission of LINE3 from a second rclpy process on its domain.

- The injector publishes on /uav_2/consensus, under uav_2's name: a message stamped
  sec = -2^31, a 5-element message, and a well-formed forgery of each real message (0.5 m
  and 0.3 m/s off, its step), interleaved with the real ones. The
  mission ends with the clean run's metrics (lockstep: the in-process engine's to 1e-12),
  every owner message recorded, the bad ones counted, and the run unhealthy for the second
  publisher alone, said at the top level: the designed outcome (uav_sim.app.graph.run_health).
- A flood of about 1000 bad messages a second on /uav_2/consensus and /uav_2/state for the
  whole mission: the owner's samples are all heard and recorded (none pushed out of a reader's
  history before it was taken), and the metrics are the engine's, bit for bit.
"""

from __future__ import annotations

import json
import os
import textwrap

import pytest

from conftest import LINE3, foreign_publisher, run_cli
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc
from uav_sim.config.scenario import load_scenario

SET = ["duration=3.0"]
TOPIC = "/uav_2/consensus"

INJECTOR = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    dt_ns = int(sys.argv[1])
    # forged step-0 estimates go out before the mission's first message and until it is heard:
    # the hearers' kinematic tracks start from the step-0 estimate the scenario gives, not from the
    # first message they hear, so these are rejected and the owner's are taken
    early = [True]
    rclpy.init()
    node = rclpy.create_node("injector")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(JointState, "/uav_2/consensus", qos)

    def msg(k, xi, dxi, ddxi, sec=None):
        m = JointState()
        m.header.frame_id = "uav_2"
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * dt_ns, 10**9)
        if sec is not None:
            m.header.stamp.sec = sec
        m.position, m.velocity, m.effort = xi, dxi, ddxi
        return m

    ours = set()  # what we published comes back to us: forge only the owner's

    def send(m):
        ours.add(tuple(m.position))
        pub.publish(m)

    def forge(real):  # each real estimate again, 0.5 m and 0.3 m/s off, right after it
        if tuple(real.position) in ours:
            return
        k = (real.header.stamp.sec * 10**9 + real.header.stamp.nanosec) // dt_ns
        xi, dxi, ddxi = list(real.position), list(real.velocity), list(real.effort)
        send(msg(k, [x + 0.5 for x in xi], [v + 0.3 for v in dxi], ddxi))
        if k % 10 == 0:
            send(msg(k, [0.0] * 6, [0.0] * 6, [0.0] * 6, sec=-2**31))  # negative stamp
            send(msg(k, [0.0] * 5, [0.0] * 5, [0.0] * 5))  # 5 elements

    def first(m):
        if m.header.frame_id == "uav_2" and m.position and tuple(m.position) not in ours:
            early[0] = False
            forge(m)

    def before_start():
        if early[0]:
            send(msg(0, [0.5] * 6, [0.3] * 6, [0.0] * 6))

    node.create_subscription(JointState, "/uav_2/consensus", first, qos)
    node.create_timer(0.02, before_start)
    print("ready", flush=True)
    rclpy.spin(node)
""")

FLOOD = textwrap.dedent("""
    import math, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    dt_ns, rate = int(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("flood")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub_c = node.create_publisher(JointState, "/uav_2/consensus", qos)
    pub_s = node.create_publisher(Odometry, "/uav_2/state", qos)

    def joint(frame, k, n, value, sec=None):
        m = JointState()
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * dt_ns, 10**9)
        if sec is not None:
            m.header.stamp.sec = sec
        m.position, m.velocity, m.effort = [value] * n, [0.0] * n, [0.0] * n
        return m

    def state(frame, k, child="uav_2"):
        m = Odometry()
        m.header.frame_id, m.child_frame_id = frame, child
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * dt_ns, 10**9)
        m.pose.pose.position.x = math.nan
        return m

    bad = [lambda k: pub_c.publish(joint("uav_2", k, 6, 0.0, sec=-2**31)),
           lambda k: pub_c.publish(joint("uav_2", k, 5, 1.0)),
           lambda k: pub_c.publish(joint("uav_2", k, 6, math.nan)),
           lambda k: pub_c.publish(joint("uav_2", 10**6 + k, 6, 1.0)),
           lambda k: pub_c.publish(serialize_message(joint("uav_2", k, 6, 1.0))[:60]),
           lambda k: pub_s.publish(state("world", k)),
           lambda k: pub_s.publish(state("world", k, child="uav_9")),
           lambda k: pub_s.publish(state("uav_2", k)),  # the pose not in world
           lambda k: pub_s.publish(state("world", 10**6 + k))]
    print("ready", flush=True)
    period, n, t0 = 0.01, 0, time.monotonic()
    while True:  # rate messages a second, in bursts every 10 ms
        for _ in range(round(rate * period)):
            bad[n % len(bad)](n // len(bad) % 300)
            n += 1
        time.sleep(max(0.0, t0 + n / rate - time.monotonic()))
""")


def _dt_ns() -> str:
    return str(round(load_scenario(LINE3).dt * 1e9))


@pytest.fixture
def injector(ros_domain):
    with foreign_publisher(INJECTOR, ros_domain, _dt_ns()) as domain:
        yield domain


@pytest.fixture
def flood(ros_domain):
    with foreign_publisher(FLOOD, ros_domain, _dt_ns(), os.environ.get("FLOOD_RATE", "1000")) as domain:
        yield domain


def _run(capsys, domain: int, bag) -> tuple[dict, dict]:
    """A lockstep LINE3 mission, one process a node (every message over DDS): (record, result.json)."""
    args = ["run", "--mode", "lockstep", "--config", LINE3, "--variant", "ref_pd", "--bag", bag, "--domain", domain,
            "--json", "--nodes-per-process", "1", *(x for s in SET for x in ("--set", s))]
    run = run_cli(args, capsys).ok(0, 1)
    assert run.record is not None and "Traceback" not in run.err, run.err[-1500:]
    return run.record, json.loads((bag.with_name("bag.run") / "result.json").read_text())


def _assert_clean(record: dict, result: dict, exact: bool = False) -> None:
    """The engine's metrics (lockstep graph == engine to 1e-12; exact: bit for bit) and a whole bag."""
    clean = run_inproc(str(LINE3), "ref_pd", SET, None)
    for key in METRIC_KEYS:
        assert record[key] == (clean[key] if exact else pytest.approx(clean[key], abs=1e-12)), key
    assert record["recorded_pct"] == 100.0, result["recorded_vs_sent"]


@pytest.mark.slow
def test_injected_stamp_size_and_forgeries_leave_the_clean_metrics(capsys, injector, no_strays):
    record, result = _run(capsys, injector, no_strays)
    _assert_clean(record, result)
    # the designed outcome: unhealthy for the second publisher alone, said at the top level
    assert record["healthy"] is False and record["health"].startswith(f"second publisher on {TOPIC}"), record
    assert all(r.startswith("second publisher on ") for r in record["health"].split("; ")), record["health"]
    reports = {r["node"]: r for r in result["reports"]}
    steps = load_scenario(LINE3, SET).steps
    for hearer in ("uav_1", "uav_3"):  # uav_2's neighbours: every real message, every bad one counted
        rep = reports[hearer]
        assert rep["received"][TOPIC] >= steps + 1  # accepted: the owner's (and what could not change a step)
        rejected = rep["rejected"][TOPIC]
        assert rejected.get("kinematic", 0) > 0 and rejected.get("wrong_size", 0) > 0, rejected
        assert rep["extra_publishers"] == {TOPIC: 1}
    recorder = reports["recorder"]  # written as evidence, counted by reason, never as the owner's
    assert recorder["retimed"][TOPIC]["negative_stamp"] > 0
    assert recorder["foreign_reasons"][TOPIC]["duplicate_step"] > 0, recorder["foreign_reasons"]
    assert record["recorded_pct"] == 100.0


@pytest.mark.slow
def test_a_flood_of_bad_messages_changes_nothing(capsys, flood, no_strays):
    record, result = _run(capsys, flood, no_strays)
    _assert_clean(record, result, exact=True)
    reports = {r["node"]: r for r in result["reports"]}
    clock = reports["clock"]
    assert clock["dropped"] == {}, clock
    for hearer in ("uav_1", "uav_3"):
        assert sum(reports[hearer]["rejected"][TOPIC].values()) > 0
    assert reports["recorder"]["foreign"][TOPIC] > 0
