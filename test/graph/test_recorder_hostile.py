"""A live lockstep mission while a second rclpy process publishes absurd header stamps
(sec = -2^31 and 2^31 - 1) on /uav_2/consensus: the bag writer takes them, the mission
ends and is scored with the clean run's metrics (lockstep: to the last bit), and the
recorder's report counts them. The run's only flaw is the second publisher itself, which
makes it unhealthy (exit 1) for that reason alone; nothing says the bag failed.
"""

from __future__ import annotations

import json
import textwrap

import pytest

from conftest import LINE3, foreign_publisher, run_cli
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc

TOPIC = "/uav_2/consensus"
SET = ["duration=2.0"]
STAMPER = textwrap.dedent("""
    import time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("stamper")
    pub = node.create_publisher(JointState, "/uav_2/consensus", QoSProfile(depth=100,
                                reliability=ReliabilityPolicy.RELIABLE))
    print("ready", flush=True)
    while True:
        for sec in (-2**31, 2**31 - 1):
            m = JointState()
            m.header.frame_id = "uav_2"
            m.header.stamp.sec = sec
            m.position, m.velocity, m.effort = [0.0] * 6, [0.0] * 6, [0.0] * 6
            pub.publish(m)
        time.sleep(0.01)  # 200 a second: a faster flood can push the owner's samples out of a reader's history
""")


@pytest.fixture
def stamper(ros_domain):
    """A publisher of absurd stamps on a reserved domain; yields the domain; always killed afterwards."""
    with foreign_publisher(STAMPER, ros_domain) as domain:
        yield domain


@pytest.mark.slow
def test_absurd_stamps_neither_stop_the_bag_writer_nor_change_the_metrics(capsys, stamper, no_strays):
    args = ["run", "--mode", "lockstep", "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays,
            "--domain", stamper, "--json", "--nodes-per-process", "1", *(x for s in SET for x in ("--set", s))]
    run = run_cli(args, capsys).ok(0, 1)
    record = run.record
    assert record is not None, run.err
    assert record["healthy"] or record["health"].startswith(f"second publisher on {TOPIC} "), record["health"]
    assert "bag" not in (record["health"] or "") and "Traceback" not in run.err
    clean = run_inproc(str(LINE3), "ref_pd", SET, None)
    for key in METRIC_KEYS:  # lockstep graph == engine: the stamps reached neither the UAVs nor the scores
        assert record[key] == clean[key], key
    result = json.loads((no_strays.with_name("bag.run") / "result.json").read_text())
    recorder = next(r for r in result["reports"] if r.get("role") == "recorder")
    retimed = recorder["retimed"][TOPIC]  # written at the receive time, and counted
    assert retimed["negative_stamp"] > 0 and retimed["future_stamp"] > 0
    assert recorder["skipped"] == {} and "health" not in recorder
