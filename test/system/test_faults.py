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
import time

import numpy as np
import pytest

from conftest import CONFIG, kill_strays
from uav_msgs_py.topics import all_topics, expected_messages
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.cli.commands import run_inproc
from uav_sim.config.scenario import load_scenario
from uav_sim.core.plan import mission_plan
from uav_sim.records.bagio import read_bag

LINE3 = CONFIG / "examples" / "line3.yaml"
PAPER = CONFIG / "paper.yaml"  # 1,200 lockstep steps: the impostor is matched long before the end
CLI = [sys.executable, "-m", "uav_sim.cli"]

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


def _env(domain: int) -> dict[str, str]:
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.fixture
def impostor():
    """Start an injector on a reserved domain; yields the domain; always killed afterwards."""
    from domain_coordinator import domain_id

    s = load_scenario(PAPER)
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
    # one process per node: the mission steps for about 4 s, time enough for the impostor's
    # endpoints to be discovered (all in one process it stepped in 1.6 s, and a hearer
    # sometimes saw none of its messages)
    try:
        r = subprocess.run([*CLI, "run", "--config", str(PAPER), "--mode", "lockstep", "--variant", "ref_pd",
                            "--bag", str(bag), "--domain", str(impostor), "--json", "--nodes-per-process", "1"],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-800:]
        record = json.loads(r.stdout.strip().splitlines()[-1])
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



def test_sigkill_of_the_recorder_then_bag_recover_keeps_every_complete_chunk(tmp_path):
    from domain_coordinator import domain_id
    from rosbags.highlevel import AnyReader

    paper = PAPER
    bag = tmp_path / "bag"
    run_dir = tmp_path / "bag.run"
    with domain_id() as domain:
        mission = subprocess.Popen([*CLI, "run", "--config", str(paper), "--mode", "lockstep", "--bag", str(bag),
                                    "--domain", str(domain), "--bag-split", "1.0", "--nodes-per-process", "1"],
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
            assert not kill_strays(run_dir / "run.json")
    assert mission.returncode == 1 and "recorder" in err, err[-500:]
    assert not (bag / "metadata.yaml").exists()
    unreadable = subprocess.run([*CLI, "score", str(bag)], capture_output=True, text=True, timeout=60)
    assert unreadable.returncode == 2 and len(unreadable.stderr.strip().splitlines()) == 1

    r = subprocess.run([*CLI, "bag", "recover", str(bag)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "metadata.yaml rewritten" in r.stdout
    s = load_scenario(paper)
    dt_ns = round(s.dt * 1e9)
    steps: dict[str, list[int]] = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            steps.setdefault(conn.topic, []).append(t // dt_ns)
    per_step_topics = [t for t in all_topics(s.n, lockstep=True) if t not in ("/formation/markers", "/diagnostics")]
    for topic in per_step_topics:
        got = sorted(steps.get(topic, []))
        assert got == list(range(len(got))), f"{topic}: a gap before the cut"  # nothing before the cut is lost
        assert len(got) >= 50, topic  # topics run ahead of each other, so a split holds some steps of each
    bad = subprocess.run([*CLI, "bag", "recover", str(tmp_path / "nothing")], capture_output=True, text=True)
    assert bad.returncode == 2 and "not a directory" in bad.stderr


def _run(args: list[str], timeout: float = 300) -> tuple[int, dict | None, str]:
    r = subprocess.run([*CLI, "run", *args, "--json"], capture_output=True, text=True, timeout=timeout)
    record = json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode in (0, 1) and r.stdout.strip() else None
    return r.returncode, record, r.stderr


def _skip_if_starved(record: dict | None) -> None:
    """A realtime run on a machine that missed more than 1 % of its 100 Hz periods says
    nothing about the fault it tested (the formation starves with or without it)."""
    missed = (record or {}).get("missed_periods_pct")
    if missed is not None and missed > 1.0:
        pytest.skip(f"this machine missed {missed:.1f} % of the 100 Hz periods: too slow to judge a realtime fault run")


def _flown(code: int, record: dict | None, err: str) -> None:
    """The mission flew to the end and was scored: exit 0, or exit 1 for a run its health
    checks flag (with the record saying so and one warning line), never a failed mission.

    Realtime fault runs on a slow 2-core host can lose the formation after a pause or a
    respawn (a node that resumes flies its missed steps one by one); the health checks now
    say so where the run used to exit 0 silently.
    """
    assert record is not None, err[-600:]
    if code == 1:
        assert record["healthy"] is False and record["health"], record
        assert [line for line in err.splitlines() if "warning: unhealthy run" in line], err[-600:]
    else:
        assert code == 0, err[-600:]


def test_a_killed_uav_neither_hangs_the_mission_nor_crashes_its_neighbours(tmp_path):
    from rosbags.highlevel import AnyReader

    bag = tmp_path / "bag"
    try:
        code, record, err = _run(["--config", str(PAPER), "--mode", "lockstep", "--bag", str(bag),
                                  "--fault", "kill:uav_4@6.0"])
    finally:
        assert not kill_strays(tmp_path / "bag.run" / "run.json")
    assert code == 0, err[-600:]
    assert record["dropped"] == {"uav_4": 600} and record["scored_uavs"] == 5
    assert record["recorded_pct"] == 100.0  # of what the surviving nodes reported sending
    reports = {r["node"]: r for r in json.loads((tmp_path / "bag.run" / "result.json").read_text())["reports"]}
    assert "uav_4" not in reports  # SIGKILL: no report, like a crash
    s = load_scenario(PAPER)
    hearers = {p.name for p in mission_plan(s, "lockstep") if p.role == "uav" and "/uav_4/consensus" in p.subscribes}
    for name in hearers:
        assert reports[name]["dropped_sources"] == {"uav_4": 600} and reports[name]["steps"] == s.steps
    dt_ns = round(s.dt * 1e9)
    steps: dict[str, list[int]] = {}
    with AnyReader([bag]) as reader:
        for conn, t, _ in reader.messages():
            steps.setdefault(conn.topic, []).append(t // dt_ns)
    for kind in ("state", "consensus", "maxdist", "desired"):
        assert sorted(steps[f"/uav_4/{kind}"]) == list(range(600))  # everything it sent before the kill
        assert sorted(steps[f"/uav_1/{kind}"]) == list(range(s.steps + 1))
    for key in ("J_total", "final_error_m", "min_separation_m"):
        assert np.isfinite(record[key]), key
    assert record["final_task_error_m"] > 1.0  # uav_5 lost its only neighbour: the formation stays broken


def _steps_of(bag) -> dict[str, list[int]]:
    from rosbags.highlevel import AnyReader

    dt_ns = round(load_scenario(PAPER).dt * 1e9)
    steps: dict[str, list[int]] = {}
    with AnyReader([bag]) as reader:
        for conn, t, _ in reader.messages():
            steps.setdefault(conn.topic, []).append(t // dt_ns)
    return steps


def _consensus_at(bag, topic: str, step: int) -> tuple[np.ndarray, np.ndarray]:
    from rosbags.highlevel import AnyReader

    dt_ns = round(load_scenario(PAPER).dt * 1e9)
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, t, raw in reader.messages(connections=conns):
            if t // dt_ns == step:
                m = reader.deserialize(raw, conn.msgtype)
                return np.array(m.position), np.array(m.velocity)
    raise AssertionError(f"{topic} has no step {step}")


def test_a_respawned_uav_rejoins_from_its_neighbours_and_the_formation_recovers(tmp_path):
    """kill:uav_4@6 --respawn (lockstep): the clock drops uav_4, holds before step 700 until
    the new process is up; uav_4 publishes again from step 700 with the neighbours' consensus
    state (not xi_r(0)), its neighbours take it back at step 701, and the formation that the
    kill alone leaves broken (uav_5's only neighbour was uav_4) closes again."""
    bag = tmp_path / "bag"
    try:
        code, record, err = _run(["--config", str(PAPER), "--mode", "lockstep", "--bag", str(bag),
                                  "--fault", "kill:uav_4@6.0", "--respawn"])
    finally:
        assert not kill_strays(tmp_path / "bag.run" / "run.json")
    assert code == 0, err[-600:]
    assert record["dropped"] == {"uav_4": 600}
    assert record["respawned"]["uav_4"]["rejoin_step"] == 700 and record["respawned"]["uav_4"]["state_from_step"] == 599
    assert record["final_task_error_m"] < 0.1 and record["respawned"]["uav_4"]["final_task_error_m"] < 0.1
    assert record["recorded_pct"] == 100.0
    s = load_scenario(PAPER)
    steps = _steps_of(bag)
    for kind in ("state", "consensus", "maxdist", "desired"):  # before the kill, and from the rejoin on
        assert sorted(steps[f"/uav_4/{kind}"]) == list(range(600)) + list(range(700, s.steps + 1)), kind
    reports = {r["node"]: r for r in json.loads((tmp_path / "bag.run" / "result.json").read_text())["reports"]}
    for name in ("uav_5", "uav_6"):  # uav_4's neighbours
        assert [e for e in reports[name]["source_events"] if e[1] == "uav_4"] == [[600, "uav_4", "dropped"],
                                                                                 [701, "uav_4", "restored"]]
    # its estimate at 700 is its neighbours' (uav_5, uav_6; weights 1) of 699, one step along their rates
    parts = [_consensus_at(bag, f"/uav_{j}/consensus", 699) for j in (5, 6)]
    want = np.mean([xi + s.dt * dxi for xi, dxi in parts], axis=0)
    got, _ = _consensus_at(bag, "/uav_4/consensus", 700)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # the same mission when the new process is up before the clock even drops uav_4 (a long
    # node timeout): the clock then never holds, and the run is still the same to the last bit
    try:
        code, again, err = _run(["--config", str(PAPER), "--mode", "lockstep", "--bag", str(tmp_path / "bag5"),
                                 "--fault", "kill:uav_4@6.0", "--respawn", "--node-timeout", "5"])
    finally:
        assert not kill_strays(tmp_path / "bag5.run" / "run.json")
    assert code == 0, err[-600:]
    assert again["J_total"] == record["J_total"] and again["respawned"] == record["respawned"]


def test_a_respawned_uav_rejoins_a_realtime_mission(tmp_path):
    """In realtime the new process rejoins when it is up (4.7-5.0 s after the kill on a busy
    2-core machine; 7.4-7.6 s when the machine ran 2.5x slower), from the state it was killed
    in: the formation has moved on meanwhile, and with 0.49 m/s^2 of horizontal authority it
    takes seconds to catch up, so the mission runs 30 s instead of 12 (a rejoin 4.7 s late
    left 2.5 m to go at 12 s, 0.007 m at 20 s; one 7.6 s late 1.1 m at 20 s)."""
    try:
        code, record, err = _run(["--config", str(PAPER), "--mode", "realtime", "--bag", str(tmp_path / "bag"),
                                  "--fault", "kill:uav_4@4.0", "--respawn", "--set", "duration=30"])
    finally:
        assert not kill_strays(tmp_path / "bag.run" / "run.json")
    _skip_if_starved(record)
    _flown(code, record, err)
    back = record["respawned"]["uav_4"]
    assert back["state_from_step"] == 399, back
    assert 500 <= back["rejoin_step"] <= 1600, back  # no sooner than 1 s after the kill, and up within 12 s
    assert back["final_task_error_m"] < 0.5 and record["recorded_pct"] == 100.0, back  # it flew back
    reports = {r["node"]: r for r in json.loads((tmp_path / "bag.run" / "result.json").read_text())["reports"]}
    for name in ("uav_5", "uav_6"):
        kinds = [e[2] for e in reports[name]["source_events"] if e[1] == "uav_4"]
        assert kinds and kinds[0] == "dropped" and kinds[-1] == "restored", kinds


@pytest.mark.parametrize("extra, message", [
    (["--respawn"], "nothing to respawn"),
    (["--respawn", "--fault", "kill:virtual_leader@1"], "only UAV nodes rejoin"),
    (["--respawn", "--fault", "kill:uav_1@1.5", "--respawn-after", "1"], "after the end of the mission"),
    (["--respawn", "--fault", "kill:uav_1@1", "--respawn-after", "0.01"], "at least 2 steps"),
    (["--fault", "kill:uav_1@1", "--fault", "kill:uav_1@1.5"], "one fault of each kind per node"),
])
def test_bad_respawn_options_exit_2(extra, message, capsys, tmp_path):
    from uav_sim.cli.commands import main

    assert main(["run", "--config", str(LINE3), "--mode", "lockstep", "--bag", str(tmp_path / "bag"), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_a_pause_shorter_than_the_node_timeout_only_delays_a_lockstep_mission(tmp_path):
    try:
        code, record, err = _run(["--config", str(LINE3), "--mode", "lockstep", "--bag", str(tmp_path / "bag"),
                                  "--fault", "pause:uav_1@1.0+1.0", "--node-timeout", "5"])
    finally:
        assert not kill_strays(tmp_path / "bag.run" / "run.json")
    assert code == 0, err[-600:]
    single = run_inproc(str(LINE3), "ref_pd", [], None)
    assert not record["dropped"] and all(record[k] == single[k] for k in METRIC_KEYS)
    assert record["wall_s"] >= 1.0  # the mission waited for the paused node


@pytest.mark.parametrize("spec, message", [
    ("explode:uav_1@1", "unknown fault"), ("kill:uav_9@1", "no node 'uav_9'"), ("kill:uav_1@99", "within the mission"),
    ("pause:uav_1@1", "needs its length"), ("kill:uav_1@1+2", "has no length"), ("kill-uav_1", "expected kill:NODE@T"),
])
def test_bad_fault_specs_exit_2(spec, message, capsys, tmp_path):
    from uav_sim.cli.commands import main

    assert main(["run", "--config", str(LINE3), "--mode", "lockstep", "--bag", str(tmp_path / "bag"),
                 "--fault", spec]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_realtime_neighbours_leave_out_a_silent_uav_and_take_it_back(tmp_path):
    """Realtime has no clock to time out: a neighbour silent for STALE_STEPS is left out of
    the sums and taken back when it publishes again (a pause); a killed one stays out."""
    from uav_sim.ros.nodes.mission_node import STALE_STEPS

    s = load_scenario(PAPER)
    plan = [p for p in mission_plan(s, "realtime") if p.role == "uav"]
    hearers_of = {u: {p.name for p in plan if f"/{u}/consensus" in p.subscribes} for u in ("uav_1", "uav_4")}
    try:
        code, record, err = _run(["--config", str(PAPER), "--mode", "realtime", "--bag", str(tmp_path / "bag"),
                                  "--fault", "pause:uav_1@3.0+1.5", "--fault", "kill:uav_4@6.0"])
    finally:
        assert not kill_strays(tmp_path / "bag.run" / "run.json")
    _skip_if_starved(record)
    _flown(code, record, err)
    assert record["killed"] == ["uav_4"] and record["scored_uavs"] == 5 and record["recorded_pct"] == 100.0
    reports = {r["node"]: r for r in json.loads((tmp_path / "bag.run" / "result.json").read_text())["reports"]}
    for name in hearers_of["uav_1"] - {"uav_4"}:
        events = [(kind, step) for step, node, kind in reports[name]["source_events"] if node == "uav_1"]
        # left out once silent for STALE_STEPS after the pause began, back in at the end (a loaded
        # machine may add drop/restore pairs of its own: realtime starves slow nodes too)
        kinds = [k for k, _ in events]
        assert kinds and kinds[-1] == "restored" and kinds.count("dropped") == kinds.count("restored"), events
        assert any(k == "dropped" and step >= 300 + STALE_STEPS for k, step in events), events
    for name in hearers_of["uav_4"]:
        assert "uav_4" in reports[name]["dropped_sources"]


def test_delay_is_emulated_on_receipt_and_said_so(tmp_path):
    try:
        r = subprocess.run([*CLI, "run", "--config", str(LINE3), "--mode", "lockstep", "--bag",
                            str(tmp_path / "bag"), "--delay", "20", "--json"], capture_output=True, text=True,
                           timeout=300)
    finally:
        assert not kill_strays(tmp_path / "bag.run" / "run.json")
    assert r.returncode == 0, r.stderr[-600:]
    assert "emulated in the nodes' receive path" in r.stderr
    record = json.loads(r.stdout.strip().splitlines()[-1])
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


def test_a_worker_whose_teardown_hangs_after_its_reports_ends_itself_and_the_mission_succeeds(tmp_path):
    from domain_coordinator import domain_id

    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(HANG_TEARDOWN)
    bag = tmp_path / "bag"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")])}
    with domain_id() as domain:
        t0 = time.monotonic()
        r = subprocess.run([*CLI, "run", "--config", str(LINE3), "--mode", "lockstep", "--bag", str(bag),
                            "--domain", str(domain), "--json"], capture_output=True, text=True, timeout=300, env=env,
                           start_new_session=True)
        stopped_s = time.monotonic() - t0
        assert not kill_strays(bag.with_name("bag.run") / "run.json")
    assert r.returncode == 0, r.stderr[-1000:]
    record = json.loads(r.stdout)
    assert record["recorded_pct"] == 100.0
    assert "killed_in_teardown" not in record  # it ended itself (TEARDOWN_S) before the orchestrator's 15 s
    assert stopped_s < 120
