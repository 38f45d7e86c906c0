"""The ROS 2 node graph: real rclpy + Fast DDS processes, each test on its own domain.

Every mission picks a free ROS_DOMAIN_ID (domain_coordinator) and keeps discovery on
localhost; the `no_strays` fixture kills whatever a test left behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import CLI, LINE3, PAPER, kill_strays, run_cli
from uav_msgs_py.qos import history_depth
from uav_msgs_py.topics import TF, bag_topics, expected_messages
from uav_sim.analysis.bag_score import score_bag
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.checks import sched_fifo_allowed
from uav_sim.app.inproc import run_inproc
from uav_sim.cli import main
from uav_sim.config.scenario import load_scenario
from uav_sim.config.variants import load_variant
from uav_sim.engine.inproc import run
from uav_sim.records.bagio import read_bag


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_bag_has_every_topic_and_message(capsys, no_strays, mode):
    record = run_cli(["run", "--mode", mode, "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays, "--json"],
                     capsys).ok().record
    s, _ = load_variant(LINE3, "ref_pd")
    expected = bag_topics(s.n, lockstep=mode == "lockstep")

    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    counts: dict[str, int] = {}
    poses, transforms = {}, {}
    with AnyReader([no_strays], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == expected
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic.endswith("/state"):  # nav_msgs: the pose in world, the twist in the UAV's frame
                assert (msg.header.frame_id, msg.child_frame_id) == ("world", conn.topic.split("/")[1])
                p = msg.pose.pose.position
                poses[conn.topic.split("/")[1], (msg.header.stamp.sec, msg.header.stamp.nanosec)] = (p.x, p.y, p.z)
            elif conn.msgtype == "sensor_msgs/msg/JointState":  # a name for every value: PlotJuggler plots
                # position[i] as <topic>/<name[i]>/position only when the lengths agree
                assert len(msg.position) == len(msg.name) == len(set(msg.name)) > 0, conn.topic
                assert len(msg.velocity) in (0, len(msg.name)) and len(msg.effort) in (0, len(msg.name))
            elif conn.topic == TF:
                (tf,) = msg.transforms
                key = (tf.header.stamp.sec, tf.header.stamp.nanosec)
                assert tf.header.frame_id == "world"
                t = tf.transform.translation
                transforms[tf.child_frame_id, key] = (t.x, t.y, t.z)
    # /tf: world -> uav_i at every state, with its position, and world -> reference at every reference
    assert {k: transforms[k] for k in poses} == poses
    assert sum(1 for child, _ in transforms if child == "reference") == s.steps + 1
    # one message per node per step on each topic; a formation view every MARKER_EVERY steps
    assert counts == {t: expected_messages(t, s.steps, s.n) for t in expected}
    assert counts["/formation/markers"] == s.steps // 10 + 1
    assert record["recorded_pct"] == 100.0  # reliable QoS, no faults: the recorder holds all that was sent
    delivery = json.loads((no_strays.with_name("bag.run") / "result.json").read_text())["recorded_vs_sent"]
    assert all(v["sent"] == v["recorded"] == counts[t] for t, v in delivery["topics"].items())

    from mcap_ros2.reader import read_ros2_messages

    files = sorted(no_strays.glob("*.mcap"))
    s_dur = s.steps * s.dt
    assert len(files) == int(s_dur // 2.0) + 1  # split every 2 s of mission time (the default)
    decoded = 0
    for path in files:
        for m in read_ros2_messages(str(path)):
            assert m.ros_msg is not None
            decoded += 1
    assert decoded == sum(counts.values())
    from mcap.reader import make_reader

    for path in files:  # one schema a message type, shared by its topics (as rosbag2 writes them)
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        assert sorted(x.name for x in summary.schemas.values()) == sorted(set(expected.values()))
    meta = (no_strays / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta and "reliability: reliable" in meta
    assert f"depth: {history_depth(s.steps)}" in meta  # the whole mission, for repairs
    from mcap.reader import make_reader

    with open(next(no_strays.glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    for key in (*METRIC_KEYS, "variant", "mode", "n_uavs", "steps", "wall_s"):
        assert key in record
    assert record["mode"] == mode


def test_bad_graph_options_exit_2(capsys, tmp_path):
    base = ["run", "--mode", "lockstep", "--config", str(LINE3)]
    assert main(base) == 2 and "give --bag DIR" in capsys.readouterr().err
    assert main([*base, "--bag", str(tmp_path / "b"), "--domain", "300"]) == 2
    assert "0..232" in capsys.readouterr().err
    existing = tmp_path / "exists"
    existing.mkdir()
    assert main([*base, "--bag", str(existing)]) == 2 and "--overwrite" in capsys.readouterr().err
    assert main([*base, "--bag", str(existing), "--overwrite"]) == 2
    assert "not a run of uav-formation" in capsys.readouterr().err and existing.exists()
    for bad in ("0", "two", "-1"):
        assert main([*base, "--bag", str(tmp_path / "c"), "--nodes-per-process", bad]) == 2
        assert "whole number >= 1 or all" in capsys.readouterr().err
    assert main([*base, "--bag", str(tmp_path / "c"), "--nodes-per-process", "all",
                 "--fault", "kill:uav_2@1.0"]) == 2
    assert "--nodes-per-process 1" in capsys.readouterr().err
    for bad in ("0", "100"):
        assert main([*base, "--bag", str(tmp_path / "c"), "--rt-priority", bad]) == 2
        assert "must be 1..99" in capsys.readouterr().err
    afile = tmp_path / "afile"
    afile.write_text("mine")
    assert main([*base, "--bag", str(afile / "sub")]) == 2 and "is a file" in capsys.readouterr().err
    assert afile.read_text() == "mine"


def test_a_refused_overwrite_keeps_the_previous_bag(capsys, tmp_path):
    """--overwrite removes the old bag only once every option has been checked."""
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "scenario.yaml").write_text("a previous run's")  # what marks a bag of ours
    (bag / "bag_0.mcap").write_bytes(b"recorded")
    bad_dt = tmp_path / "neg_dt.yaml"
    bad_dt.write_text(LINE3.read_text().replace("dt: 0.01", "dt: -0.01"))
    assert "dt: -0.01" in bad_dt.read_text()
    base = ["run", "--mode", "lockstep", "--bag", str(bag), "--overwrite"]
    for extra in (["--config", str(bad_dt)], ["--config", str(LINE3), "--domain", "999"],
                  ["--config", str(LINE3), "--fault", "garbage"], ["--config", str(LINE3), "--bag-split", "0"]):
        assert main([*base, *extra]) == 2, extra
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert (bag / "bag_0.mcap").read_bytes() == b"recorded", extra
    runs = tmp_path / "runs"
    old = runs / "line3" / "traditional-lockstep"
    old.mkdir(parents=True)
    (old / "scenario.yaml").write_text("a previous run's")
    assert main(["compare", "--mode", "lockstep", "--config", str(LINE3), "--runs", str(runs), "--overwrite",
                 "--domain", "999", "--quiet"]) == 2
    assert (old / "scenario.yaml").read_text() == "a previous run's"


@pytest.mark.slow
@pytest.mark.parametrize("variant,per_process", [("no_ref", "auto"), ("ref_pd", "auto"), ("ref_pd", "1")])
def test_lockstep_equals_the_engine(capsys, no_strays, variant, per_process):
    """The proof that the graph implements the same algorithm: same trajectories, same metrics,
    with every node in one process (the default) and with a process per node."""
    args = ["duration=5.0"]
    record = run_cli(["run", "--mode", "lockstep", "--config", PAPER, "--variant", variant, "--bag", no_strays,
                      "--json", *sum((["--set", a] for a in args), []), "--nodes-per-process", per_process],
                     capsys).ok().record
    s, _ = load_variant(PAPER, variant, args)
    engine = run(s, variant)
    bag = read_bag(no_strays)
    assert np.abs(bag.pos - engine.pos).max() <= 1e-9
    assert np.abs(bag.r_d - engine.r_d).max() <= 1e-9
    inproc = run_inproc(str(PAPER), variant, args, None)
    for key in METRIC_KEYS:
        assert record[key] == pytest.approx(inproc[key], abs=1e-9), key


@pytest.mark.slow
def test_lockstep_with_the_safety_filter_acting_equals_the_engine(capsys, no_strays):
    """Ds just under the line's 0.8 m spacing: the filter corrects the UAVs in the roll, and the
    nodes, hearing every UAV's /uav_j/state, correct them as the engine does, to the last bit."""
    acting = ["safety.enabled=true", "safety.radius_m=0.74"]
    record = run_cli(["run", "--mode", "lockstep", "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays,
                      "--json", *(f for a in acting for f in ("--set", a))], capsys).ok().record
    inproc = run_inproc(str(LINE3), "ref_pd", acting, None)
    for key in METRIC_KEYS:
        assert record[key] == pytest.approx(inproc[key], abs=1e-12), key
    assert run(load_scenario(LINE3, acting)).safety_active_steps > 0


@pytest.mark.slow
def test_nodes_packed_per_process_give_the_same_run(capsys, no_strays):
    record = run_cli(["run", "--mode", "lockstep", "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays,
                      "--json", "--nodes-per-process", "3"], capsys).ok().record
    inproc = run_inproc(str(LINE3), "ref_pd", [], None)
    for key in METRIC_KEYS:
        assert record[key] == pytest.approx(inproc[key], abs=1e-12), key
    info = json.loads(no_strays.with_name("bag.run").joinpath("run.json").read_text())
    assert ["uav_1", "uav_2", "uav_3"] in info["nodes"].values()


@pytest.mark.slow
@pytest.mark.parametrize("intra", ["on", "off"])
def test_every_node_in_one_process_gives_the_same_run(capsys, no_strays, intra):
    """The default layout (auto, without faults or loss: all), with the nodes handing their
    messages over directly (the default) or through Fast DDS: the same lockstep run, a whole bag."""
    record = run_cli(["run", "--mode", "lockstep", "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays,
                      "--json", "--intra-process", intra], capsys).ok().record
    inproc = run_inproc(str(LINE3), "ref_pd", [], None)
    for key in METRIC_KEYS:
        assert record[key] == pytest.approx(inproc[key], abs=1e-12), key
    assert record["recorded_pct"] == 100.0
    info = json.loads(no_strays.with_name("bag.run").joinpath("run.json").read_text())
    assert len(info["nodes"]) == 1
    assert set(next(iter(info["nodes"].values()))) == {"uav_1", "uav_2", "uav_3", "virtual_leader", "clock",
                                                       "recorder", "formation_view"}
    reports = json.loads(no_strays.with_name("bag.run").joinpath("result.json").read_text())["reports"]
    stats = reports[0]["process_intra"]
    if intra == "off":
        assert stats is None
    else:  # every message handed over, none written to DDS: nobody outside the process listened
        steps = load_variant(LINE3, "ref_pd")[0].steps
        assert stats["delivered"] > 10 * steps
        assert stats["written"] == 0


@pytest.mark.slow
def test_compare_over_the_graph_runs_every_variant(capsys, no_strays, tmp_path):
    """compare parses the graph options once per variant: every variant's lockstep run equals
    the engine's."""
    runs = tmp_path / "runs"  # under tmp_path: no_strays reaps every variant's run
    records = run_cli(["compare", "--mode", "lockstep", "--config", LINE3, "--runs", runs, "--nodes-per-process", "3",
                       "--json"], capsys).ok().record  # a JSON list, one record per variant
    assert [r["variant"] for r in records] == ["traditional", "no_ref", "ref_pd", "proposed", "leader_follower"]
    for r in records:
        assert r["J_total"] == pytest.approx(run_inproc(str(LINE3), r["variant"], [], None)["J_total"], abs=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("per_process", ["1", "all"])  # all: one timer ticks every node of the process
def test_realtime_paper_scenario_matches_the_engine(capsys, no_strays, per_process):
    run = run_cli(["run", "--mode", "realtime", "--config", PAPER, "--variant", "ref_pd", "--bag", no_strays,
                   "--json", "--nodes-per-process", per_process], capsys).ok(0, 1)  # 1: unhealthy, still scored
    record = run.record
    inproc = run_inproc(str(PAPER), "ref_pd", [], None)
    # late steps fly on older values: the runs part ways, and a starved one can drift apart until its
    # health checks flag it (exit 1): that says nothing of the stack, so it is judged after this
    if record["missed_periods_pct"] > 5.0:
        pytest.skip(f"this machine missed {record['missed_periods_pct']:.1f} % of the 100 Hz periods "
                    f"(--nodes-per-process {per_process}): too slow to compare realtime with the engine")
    run.ok()
    # all in one process: within 10 % of the engine. Nine processes on two cores: late steps fly on
    # older neighbour values and J spreads widely (2.91, 3.18 and 5.45 against the engine's 2.34 on
    # loaded machines), so that layout must only converge: at most 4x the engine's J (no_ref, which
    # lacks the reference controller, is 4.7x) and the engine's final formation error within 0.1 m
    if per_process == "all":
        assert record["J_total"] == pytest.approx(inproc["J_total"], rel=0.10)
    else:
        assert record["J_total"] <= 4.0 * inproc["J_total"]
    assert record["final_task_error_m"] <= inproc["final_task_error_m"] + 0.1
    assert record["healthy"] is True
    assert score_bag(no_strays)["J_total"] == record["J_total"]
    assert record["accel_violation_s"] <= 0.05
    reports = json.loads(no_strays.with_name("bag.run").joinpath("result.json").read_text())["reports"]
    steps = load_variant(PAPER, "ref_pd")[0].steps
    assert {r["node"]: r["steps"] for r in reports if r["role"] in ("uav", "leader")} == {
        **{f"uav_{i}": steps for i in range(1, 7)}, "virtual_leader": steps}
    for rep in (r for r in reports if r["role"] == "uav"):  # every accepted input is aged on arrival
        age = rep["message_age_ms"]
        # step k is never published before it is due at t0 + k dt (the sender and the receiver
        # read the same host clock; 0.1 ms allows for converting it between time bases)
        assert age["n"] == sum(rep["received"].values()), rep
        assert -0.1 <= age["min"] <= age["p50"] <= age["p99"] < 1000.0, age
        # each input is paired with its publisher's log: every message is timed, and none
        # arrives before it was sent (a wrong pairing gives negative or missing latencies)
        lat = rep["latency_ms"]
        assert lat["n"] == age["n"] and 0.0 <= lat["min"] <= lat["p50"] <= lat["p99"] <= lat["max"], lat
        assert lat["p50"] <= age["p50"] + 0.1, (lat, age)  # publishing comes after the step is due
    n_paired = sum(r["latency_ms"]["n"] for r in reports if "latency_ms" in r)
    assert n_paired > 0 and record["latency_p50_ms"] <= record["latency_p99_ms"]  # the mission's, pooled
    missed = sum(r["missed_periods"] for r in reports if r["role"] in ("uav", "leader"))
    assert record["missed_periods_pct"] == pytest.approx(100 * missed / (7 * steps))


@pytest.mark.slow
@pytest.mark.root
@pytest.mark.skipif(not hasattr(os, "SCHED_FIFO") or not sched_fifo_allowed(5),
                    reason="SCHED_FIFO needs root or CAP_SYS_NICE on this machine")
def test_rt_priority_runs_every_node_process_under_sched_fifo(capsys, no_strays):
    record = run_cli(["run", "--mode", "realtime", "--config", LINE3, "--variant", "ref_pd", "--bag", no_strays,
                      "--json", "--rt-priority", "5"], capsys).ok().record
    assert record["recorded_pct"] == 100.0
    reports = json.loads(no_strays.with_name("bag.run").joinpath("result.json").read_text())["reports"]
    assert reports and all(r["process_sched_fifo"] for r in reports)
    assert os.sched_getscheduler(0) != os.SCHED_FIFO  # the CLI tried it on itself, then changed back


@pytest.mark.slow
def test_sigint_mid_run_leaves_a_readable_bag(no_strays):
    bag = no_strays
    proc = subprocess.Popen([*CLI, "run", "--mode", "realtime", "--config", str(PAPER), "--variant", "ref_pd",
                             "--bag", str(bag)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run_json = bag.with_name("bag.run") / "run.json"
    try:
        deadline = time.monotonic() + 120
        while not (bag / "metadata.yaml").exists() and not (bag.exists() and list(bag.glob("*.mcap"))):
            assert time.monotonic() < deadline and proc.poll() is None, proc.stderr.read() if proc.poll() else "slow"
            time.sleep(0.1)
        time.sleep(4.0)  # well into the 12 s mission
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    strays = kill_strays(run_json)  # as the CLI ended (the nodes run in sessions of their own)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert not strays, f"the interrupted CLI left {strays} running"
    from rosbags.highlevel import AnyReader

    s = load_variant(PAPER, "ref_pd")[0]
    whole = sum(expected_messages(t, s.steps, s.n) for t in bag_topics(s.n, lockstep=False))
    with AnyReader([bag]) as reader:
        n = sum(1 for _ in reader.messages())
    assert 0 < n < whole, (n, whole)  # some, not all: the mission was cut short
