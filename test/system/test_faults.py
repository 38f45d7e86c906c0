"""Faults against live missions: bad messages, crowded domains, a killed recorder, a paused node,
delayed links and a worker whose tear-down hangs (killed and respawned UAVs: test_node_faults.py).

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
import textwrap
import time

import pytest

from conftest import CLI, LINE3, PAPER, bag_steps, foreign_publisher, kill_strays, run_cli, run_cli_process
from uav_msgs_py.topics import all_topics, bag_topics, expected_messages
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc
from uav_sim.config.scenario import load_scenario
from uav_sim.core.plan import mission_plan
from uav_sim.records.bagio import read_bag

# PAPER: 1,200 lockstep steps, so the impostor is matched long before the end
INJECTOR = textwrap.dedent("""
    import math, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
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
        pub_c.publish(serialize_message(msg("uav_2", k, [1.0] * 6))[:60])  # truncated: wrong_size
        k = (k + 1) % (steps + 1)
        time.sleep(0.004)
""")


@pytest.fixture
def impostor(ros_domain):
    """Start an injector on a reserved domain; yields the domain; always killed afterwards."""
    s = load_scenario(PAPER)
    with foreign_publisher(INJECTOR, ros_domain, str(round(s.dt * 1e9)), str(s.steps)) as domain:
        yield domain


@pytest.mark.slow
def test_bad_messages_are_dropped_counted_and_change_nothing(impostor, no_strays, tmp_path):
    bag = no_strays
    # one process per node: the mission steps for about 4 s, time enough for the impostor's
    # endpoints to be discovered (all in one process it stepped in 1.6 s, and a hearer
    # sometimes saw none of its messages)
    record = run_cli_process(["run", "--config", PAPER, "--mode", "lockstep", "--variant", "ref_pd", "--bag", bag,
                              "--domain", impostor, "--json", "--nodes-per-process", "1"]).ok(1).record
    # a second publisher on a UAV's input topics: the run is unhealthy, and says why at the top
    # and that is the only reason: no injected value reached an estimate, here or in the bag
    assert record["healthy"] is False
    assert all(r.startswith("second publisher on /uav_2/") for r in record["health"].split("; ")), record["health"]
    single = run_inproc(str(PAPER), "ref_pd", [], None)
    for key in METRIC_KEYS:  # the injected values never reached the algorithms
        assert record[key] == single[key], key

    s = load_scenario(PAPER)
    plan = mission_plan(s, "lockstep")
    hearers = {p.name for p in plan if p.role == "uav" and "/uav_2/consensus" in p.subscribes}
    assert hearers
    result = json.loads((tmp_path / "bag.run" / "result.json").read_text())
    reports = {rep["node"]: rep for rep in result["reports"]}
    for name in hearers:
        rejected = reports[name]["rejected"]
        assert rejected["/uav_2/consensus"]["non_finite"] > 0 and rejected["/uav_2/consensus"]["future_step"] > 0
        assert rejected["/uav_2/maxdist"]["unexpected_sender"] > 0
        assert rejected["/uav_2/consensus"]["wrong_size"] > 0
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


@pytest.mark.slow
def test_two_missions_at_once_stay_apart(no_strays, tmp_path):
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
    assert all(p.returncode == 0 for p in procs), [o[1][-400:] for o in outs]
    records = [json.loads(o[0].strip().splitlines()[-1]) for o in outs]
    assert records[0]["domain"] != records[1]["domain"]
    s = load_scenario(LINE3)
    from rosbags.highlevel import AnyReader

    for b in bags:
        with AnyReader([b]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {t: expected_messages(t, s.steps, s.n) for t in bag_topics(s.n, lockstep=True)}


@pytest.mark.slow
def test_sigkill_of_the_recorder_then_bag_recover_keeps_every_complete_chunk(ros_domain, no_strays, tmp_path):

    paper = PAPER
    bag = no_strays
    run_dir = tmp_path / "bag.run"
    mission = subprocess.Popen([*CLI, "run", "--config", str(paper), "--mode", "lockstep", "--bag", str(bag),
                                "--domain", str(ros_domain), "--bag-split", "1.0", "--nodes-per-process", "1"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list(bag.glob("*.mcap"))) < 4:  # >= 3 finished splits of 1 s, mid-mission
            assert mission.poll() is None, mission.communicate()[1][-500:]
            assert time.monotonic() < deadline, "the bag did not grow"
            time.sleep(0.05)
        pids = json.loads((run_dir / "run.json").read_text())["pids"]
        recorder = next(pid for name, pid in pids.items() if name.startswith("recorder"))
        os.kill(recorder, signal.SIGKILL)
        _, err = mission.communicate(timeout=120)
    finally:
        if mission.poll() is None:
            os.killpg(mission.pid, signal.SIGKILL)
            mission.communicate()
    assert mission.returncode == 1 and "recorder" in err, err[-500:]
    assert not (bag / "metadata.yaml").exists()
    unreadable = run_cli_process(["score", bag], timeout=60)
    assert unreadable.code == 2 and len(unreadable.err.strip().splitlines()) == 1

    r = run_cli_process(["bag", "recover", bag], timeout=120)
    assert r.code == 0, r.err
    assert "metadata.yaml rewritten" in r.out
    s = load_scenario(paper)
    steps = bag_steps(bag, round(s.dt * 1e9))  # every message deserializes
    per_step_topics = [t for t in all_topics(s.n, lockstep=True) if t not in ("/formation/markers", "/diagnostics")]
    for topic in per_step_topics:
        got = sorted(steps.get(topic, []))
        assert got == list(range(len(got))), f"{topic}: a gap before the cut"  # nothing before the cut is lost
        assert len(got) >= 50, topic  # topics run ahead of each other, so a split holds some steps of each
    bad = run_cli_process(["bag", "recover", tmp_path / "nothing"])
    assert bad.code == 2 and "not a directory" in bad.err


@pytest.mark.slow
def test_a_pause_shorter_than_the_node_timeout_only_delays_a_lockstep_mission(no_strays):
    record = run_cli_process(["run", "--config", LINE3, "--mode", "lockstep", "--bag", no_strays,
                              "--fault", "pause:uav_1@1.0+1.0", "--node-timeout", "5", "--json"]).ok().record
    single = run_inproc(str(LINE3), "ref_pd", [], None)
    assert not record["dropped"] and all(record[k] == single[k] for k in METRIC_KEYS)
    assert record["wall_s"] >= 1.0  # the mission waited for the paused node


@pytest.mark.parametrize("spec, message", [
    ("explode:uav_1@1", "unknown fault"), ("kill:uav_9@1", "no node 'uav_9'"), ("kill:uav_1@99", "within the mission"),
    ("pause:uav_1@1", "needs its length"), ("kill:uav_1@1+2", "has no length"), ("kill-uav_1", "expected kill:NODE@T"),
])
def test_bad_fault_specs_exit_2(spec, message, capsys, tmp_path):
    code, _, err = run_cli(["run", "--config", LINE3, "--mode", "lockstep", "--bag", tmp_path / "bag", "--fault", spec],
                           capsys)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_delay_is_emulated_on_receipt_and_said_so(no_strays):
    r = run_cli_process(["run", "--config", LINE3, "--mode", "lockstep", "--bag", no_strays, "--delay", "20", "--json"])
    r.ok()
    assert "emulated in the nodes' receive path" in r.err
    record = r.record
    single = run_inproc(str(LINE3), "ref_pd", [], None)
    assert all(record[k] == single[k] for k in METRIC_KEYS)  # lockstep: later, not different
    s = load_scenario(LINE3)
    assert record["delay_ms"] == 20 and record["wall_s"] >= s.steps * 0.020  # one delayed hop per step at least


HANG_TEARDOWN = textwrap.dedent("""
    # test hook, loaded by every Python process of the run: the workers' rclpy tear-down hangs
    import sys
    if "--nodes" in sys.argv:
        import time
        import rclpy
        rclpy.try_shutdown = lambda *a, **k: time.sleep(600)
""")


@pytest.mark.slow
def test_a_worker_whose_teardown_hangs_after_its_reports_ends_itself_and_the_mission_succeeds(ros_domain, no_strays,
                                                                                             tmp_path):
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(HANG_TEARDOWN)
    bag = no_strays
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")])}
    t0 = time.monotonic()
    r = run_cli_process(["run", "--config", LINE3, "--mode", "lockstep", "--bag", bag, "--domain", ros_domain,
                         "--json"], env=env, start_new_session=True)
    stopped_s = time.monotonic() - t0
    strays = kill_strays(bag.with_name("bag.run") / "run.json")  # as the CLI ended: no worker hangs on
    assert r.code == 0, r.err[-1000:]
    assert not strays, f"processes left running: {strays}"
    record = json.loads(r.out)
    assert record["recorded_pct"] == 100.0
    assert "killed_in_teardown" not in record  # it ended itself (TEARDOWN_S) before the orchestrator's 15 s
    assert stopped_s < 120
