"""Bad messages and crowded domains against a live lockstep mission (issue 7).

An impostor process on the mission's domain publishes NaN estimates and far-future steps
under uav_2's name, and max-distance messages signed by a UAV that does not exist. Every
one of them must be dropped and counted (node reports, /diagnostics in the bag), the
second publisher on /uav_2/consensus must be reported, and the trajectories must equal
the in-process run to the last bit. Two missions started together must stay apart.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from conftest import CONFIG, kill_strays
from uav_msgs_py.topics import all_topics, expected_messages
from uav_sim.bagio import read_bag
from uav_sim.cli import run_inproc
from uav_sim.metrics import METRIC_KEYS
from uav_sim.plan import mission_plan
from uav_sim.scenario import load_scenario

LINE3 = CONFIG / "examples" / "line3.yaml"
CLI = [sys.executable, "-m", "uav_sim.cli"]

INJECTOR = textwrap.dedent("""
    import math, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    dt_ns, steps = int(sys.argv[1]), int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("impostor")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub_c = node.create_publisher(JointState, "/uav_2/consensus", qos)
    pub_m = node.create_publisher(JointState, "/uav_2/maxdist", qos)

    def msg(frame, k, values):
        m = JointState()
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * dt_ns, 10**9)
        m.position, m.velocity, m.effort = values, [0.0] * 6, [0.0] * 6
        return m

    print("ready", flush=True)
    k = 0
    while True:
        pub_c.publish(msg("uav_2", k, [math.nan] * 6))  # non_finite
        pub_c.publish(msg("uav_2", 10**6 + k, [1.0] * 6))  # future_step
        pub_m.publish(msg("uav_9", k, [1.0, 0, 0, -1.0, 0, 0]))  # unexpected_sender
        k = (k + 1) % (steps + 1)
        time.sleep(0.004)
""")


def _env(domain: int) -> dict[str, str]:
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.fixture
def impostor():
    """Start an injector on a reserved domain; yields the domain; always killed afterwards."""
    from domain_coordinator import domain_id

    s = load_scenario(LINE3)
    with domain_id() as domain:
        proc = subprocess.Popen([sys.executable, "-c", INJECTOR, str(round(s.dt * 1e9)), str(s.steps)],
                                env=_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        try:
            assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
            yield domain
        finally:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()


def test_bad_messages_are_dropped_counted_and_change_nothing(impostor, tmp_path):
    bag = tmp_path / "bag"
    r = subprocess.run([*CLI, "run", "--config", str(LINE3), "--mode", "lockstep", "--variant", "ref_pd",
                        "--bag", str(bag), "--domain", str(impostor), "--json"],
                       capture_output=True, text=True, timeout=300)
    try:
        assert r.returncode == 0, r.stderr[-800:]
        record = json.loads(r.stdout.strip().splitlines()[-1])
        single = run_inproc(str(LINE3), "ref_pd", [], None)
        for key in METRIC_KEYS:  # the injected values never reached the algorithms
            assert record[key] == single[key], key

        s = load_scenario(LINE3)
        plan = mission_plan(s, "lockstep")
        hearers = {p.name for p in plan if p.role == "uav" and "/uav_2/consensus" in p.subscribes}
        assert hearers
        result = json.loads((tmp_path / "bag.run" / "result.json").read_text())
        reports = {rep["node"]: rep for rep in result["reports"]}
        for name in hearers:
            rejected = reports[name]["rejected"]
            assert rejected["/uav_2/consensus"]["non_finite"] > 0 and rejected["/uav_2/consensus"]["future_step"] > 0
            assert rejected["/uav_2/maxdist"]["unexpected_sender"] > 0
            assert reports[name]["extra_publishers"] == {"/uav_2/consensus": 1, "/uav_2/maxdist": 1}
            assert reports[name]["received"]["/uav_2/consensus"] == s.steps + 1  # every real message
        assert reports["recorder"]["foreign"]["/uav_2/maxdist"] > 0  # recorded as evidence, not counted

        from rosbags.highlevel import AnyReader

        warned = set()
        with AnyReader([bag]) as reader:
            conns = [c for c in reader.connections if c.topic == "/diagnostics"]
            assert sum(c.msgcount for c in conns) == expected_messages("/diagnostics", s.steps, s.n)
            for conn, _, raw in reader.messages(connections=conns):
                for st in reader.deserialize(raw, conn.msgtype).status:
                    keys = {kv.key for kv in st.values}
                    if st.level == 1 and "rejected /uav_2/consensus non_finite" in keys:
                        warned.add(st.name)
        assert warned == hearers
        assert read_bag(bag).skipped["/uav_2/consensus"] > 0  # the analysis reads the owner's values only
    finally:
        assert not kill_strays(tmp_path / "bag.run" / "run.json")


def test_two_missions_at_once_stay_apart(tmp_path):
    bags = [tmp_path / "one", tmp_path / "two"]
    procs = [subprocess.Popen([*CLI, "run", "--config", str(LINE3), "--mode", "lockstep", "--bag", str(b), "--json"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
             for b in bags]
    try:
        outs = [p.communicate(timeout=300) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.communicate()
        for b in bags:
            assert not kill_strays(b.with_name(b.name + ".run") / "run.json")
    assert all(p.returncode == 0 for p in procs), [o[1][-400:] for o in outs]
    records = [json.loads(o[0].strip().splitlines()[-1]) for o in outs]
    assert records[0]["domain"] != records[1]["domain"]
    s = load_scenario(LINE3)
    from rosbags.highlevel import AnyReader

    for b in bags:
        with AnyReader([b]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {t: expected_messages(t, s.steps, s.n) for t in all_topics(s.n, lockstep=True)}

