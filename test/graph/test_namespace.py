"""A mission under a ROS namespace: every node and topic under it, the nodes' validation unchanged
(a sender comes from the message and the topic a node subscribed for, not from the resolved
name), and a stock rclpy subscriber in another process hears world-framed Odometry."""

from __future__ import annotations

import json

import pytest

from conftest import LINE3, foreign_publisher, heard_messages, listener_program, run_cli
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc

pytestmark = [pytest.mark.ros]

LISTENER = listener_program(
    "nav_msgs.msg.Odometry",
    "[msg.header.frame_id, msg.child_frame_id, msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec]",
    qos="QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)")


@pytest.mark.slow
def test_a_namespaced_lockstep_run_flies_the_engine_run(no_strays, capsys):
    """Every input validated and taken as in the engine under /fleet_a: nothing was rejected."""
    record = run_cli(["run", "--mode", "lockstep", "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays,
                      "--namespace", "fleet_a", "--json", "--set", "duration=3.0"], capsys).ok().record
    inproc = run_inproc(str(LINE3), "ref_pd", ["duration=3.0"], None)
    for key in METRIC_KEYS:
        assert record[key] == pytest.approx(inproc[key], abs=1e-12), key
    assert record["healthy"] is True and record["bag_rejected"] == {}, record["health"]
    info = json.loads(no_strays.with_name("bag.run").joinpath("run.json").read_text())
    assert info["namespace"] == "/fleet_a"


@pytest.mark.slow
def test_a_stock_subscriber_hears_world_framed_states_under_the_namespace(ros_domain, no_strays, capsys):
    """Realtime, so that the listener's discovery (seconds on a loaded machine: a lockstep mission of
    this size steps in a fraction of one) is over long before the mission is."""
    heard = no_strays.with_name("heard.json")
    with foreign_publisher(LISTENER, ros_domain, str(heard), "/fleet_a/uav_2/state") as domain:
        record = run_cli(["run", "--mode", "realtime", "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays,
                          "--domain", domain, "--namespace", "fleet_a", "--json", "--set", "duration=4.0"],
                         capsys).ok(0, 1).record
        got = heard_messages(heard, 1)
    assert record["bag_rejected"] == {}
    assert got, "no state heard under /fleet_a"
    assert {(frame, child) for frame, child, _ in got} == {("world", "uav_2")}
    stamps = [t for _, _, t in got]
    assert stamps == sorted(stamps) and stamps[0] >= 0 and stamps[-1] <= 4 * 10**9


@pytest.mark.parametrize("bad", ["9fleet", "fleet a", "fleet//a", "~/x", "a" * 300, "fleet-a"])
def test_a_bad_namespace_is_one_line_and_exit_2(bad, tmp_path, capsys):
    r = run_cli(["run", "--mode", "lockstep", "--config", LINE3, "--bag", tmp_path / "bag", "--namespace", bad],
                capsys)
    assert r.code == 2 and "--namespace" in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not (tmp_path / "bag").exists()
