"""The typed boundaries: MissionOptions in, RunRecord out, and the worker/orchestrator protocol.

The dict form of a RunRecord is what `--json` prints and result.json holds: its keys, their
order and their values must not change, since scoring, reports and users' scripts read them.
"""

from __future__ import annotations

import json
import math

import pytest

from conftest import LINE3, run_cli
from uav_sim.app import (
    ConfigError,
    Layout,
    MissionOptions,
    Mode,
    Role,
    RunRecord,
    check,
    run,
    run_parallel,
    start,
)
from uav_sim.app.inproc import run_inproc
from uav_sim.app.record import metric_keys
from uav_sim.ros.launch.protocol import (
    Command,
    Event,
    WorkerArgs,
    command_line,
    event_line,
    parse_command,
    parse_event,
)

# the key order of every kind of record, as the CLI has always printed it
INPROC_KEYS = ["variant", "mode", "scenario", "n_uavs", "steps", "wall_s", "tuned", *metric_keys(), "healthy",
               "health"]
GRAPH_KEYS = ["variant", "mode", "scenario", "n_uavs", "steps", "wall_s", "startup_s", "bag", "domain", "tuned",
              *metric_keys(), "healthy", "health", "recorded_pct"]
PARTIAL_KEYS = ["variant", "mode", "scenario", "part", "wall_s", "startup_s", "domain", "steps", "healthy", "health"]


def _metrics(value: float = 0.5) -> dict:
    return {k: value for k in metric_keys()}


def test_options_take_plain_strings_and_round_trip_through_json():
    o = MissionOptions("c.yaml", "proposed", mode="realtime", overrides=["consensus.kappa=8"], bag="runs/x",
                       nodes_per_process="3", executor="single", faults="kill:uav_4@6.0", roles=["uav"])
    assert o.mode is Mode.REALTIME and o.mode == "realtime" and o.mode.graph and not Mode.INPROC.graph
    assert o.nodes_per_process == 3 and o.faults == ("kill:uav_4@6.0",) and o.overrides == ("consensus.kappa=8",)
    assert MissionOptions("c.yaml", nodes_per_process="all").nodes_per_process is Layout.ALL
    assert MissionOptions("c.yaml", nodes_per_process="abc").nodes_per_process == "abc"  # check() says why
    doc = json.loads(json.dumps(o.to_dict()))
    assert doc["mode"] == "realtime" and doc["executor"] == "single" and doc["faults"] == ["kill:uav_4@6.0"]
    assert MissionOptions.from_dict(doc) == o
    with pytest.raises(TypeError, match="colour"):
        MissionOptions.from_dict({**doc, "colour": "red"})
    with pytest.raises(ValueError):
        MissionOptions("c.yaml", mode="sideways")


def test_enums_read_as_their_strings():
    assert f"{Mode.LOCKSTEP}" == str(Mode.LOCKSTEP) == "lockstep" == Mode.LOCKSTEP
    assert json.dumps([Role.CLOCK, Mode.INPROC]) == '["clock", "inproc"]'
    assert "uav" in (Role.UAV, Role.LEADER) and {Role.RECORDER: 1}["recorder"] == 1


@pytest.mark.parametrize("record, keys", [
    (RunRecord("ref_pd", "inproc", "line3", 200, 0.1, True, "", n_uavs=3, metrics=_metrics()), INPROC_KEYS),
    (RunRecord("ref_pd", "lockstep", "line3", 200, 2.0, True, "", n_uavs=3, metrics=_metrics(), startup_s=9.0,
               bag="runs/x", domain=7, recorded_pct=100.0), GRAPH_KEYS),
    (RunRecord("ref_pd", "realtime", "line3", 200, 2.0, False, "formation error", n_uavs=3, metrics=_metrics(),
               startup_s=9.0, bag="runs/x", domain=7, tuned="t.yaml", recorded_pct=99.5,
               cpu_ms_per_step={"uav_1": 0.55, "recorder+formation_view": 1.1}, missed_periods_pct=None,
               latency_p50_ms=0.4, latency_p99_ms=None, killed_in_teardown=["uav_1"], delay_ms=5.0,
               delay_emulated="receive path", loss_pct=10, radio_packets=1000, radio_dropped_pct=9.8,
               faults=["kill:uav_3@step 50"], dropped={}, killed=["uav_3"], scored_uavs=2,
               respawned={"uav_3": {"rejoin_step": 100, "state_from_step": 49, "final_task_error_m": 0.03}},
               rejoined_after_pause={"uav_1": {"rejoins": 1, "rejoin_step": 160, "final_task_error_m": 0.2}},
               gaps={"uav_1": [[80, 159]], "uav_3": [[50, 99]]}),
     [*GRAPH_KEYS, "cpu_ms_per_step", "missed_periods_pct", "latency_p50_ms", "latency_p99_ms", "killed_in_teardown",
      "delay_ms", "delay_emulated", "loss_pct", "radio_packets", "radio_dropped_pct", "faults", "dropped", "killed",
      "scored_uavs", "respawned", "rejoined_after_pause", "gaps"]),
    (RunRecord("ref_pd", "lockstep", "line3", 200, 2.0, True, "", part=["uav_1"], startup_s=9.0, domain=7),
     PARTIAL_KEYS),
], ids=["inproc", "lockstep", "realtime with everything", "partial"])
def test_a_record_keeps_its_keys_and_round_trips(record, keys):
    d = record.to_dict()
    assert list(d) == keys
    assert RunRecord.from_dict(d) == record
    assert RunRecord.from_dict(json.loads(json.dumps(record.to_json()))) == record
    assert d["mode"] == record.mode.value and type(d["mode"]) is str


def test_a_record_of_a_real_run_loads_back_unchanged(capsys, tmp_path):
    """`run --json` of an in-process flight, its dict from run_inproc, and result.json written and loaded."""
    printed = run_cli(["run", "--config", LINE3, "--json"], capsys).ok().record
    assert list(printed) == INPROC_KEYS
    record = RunRecord.from_dict(printed)
    assert record.to_json() == printed and record.mode is Mode.INPROC
    same = run_inproc(LINE3, "ref_pd", [], None)
    assert {k: v for k, v in same.items() if k != "wall_s"} == {k: v for k, v in printed.items() if k != "wall_s"}
    record.delivery = {"total_pct": 100.0, "topics": {}}
    path = record.write(tmp_path)
    doc = json.loads(path.read_text())
    assert list(doc) == [*INPROC_KEYS, "recorded_vs_sent", "reports", "fault_events"]
    loaded = RunRecord.load(tmp_path)
    assert loaded == record and loaded.delivery == record.delivery


def test_non_finite_numbers_are_null_in_json_only():
    r = RunRecord("no_ref", "inproc", "x", 10, float("nan"), True, "", n_uavs=1, metrics=_metrics(float("inf")))
    assert math.isnan(r.to_dict()["wall_s"]) and r.to_json()["wall_s"] is None
    assert all(r.to_json()[k] is None for k in metric_keys())


def test_check_refuses_bad_options_and_resolves_the_layout():
    with pytest.raises(ConfigError, match="--fault: acts on the ROS 2 node graph"):
        check(MissionOptions(LINE3, faults=["kill:uav_1@1"]))
    with pytest.raises(ConfigError, match="--bag: --mode lockstep records a bag"):
        check(MissionOptions(LINE3, mode="lockstep"))
    with pytest.raises(ConfigError, match="--nodes-per-process: must be a whole number >= 1 or all, got abc"):
        check(MissionOptions(LINE3, mode="lockstep", bag="b", nodes_per_process="abc"))
    assert check(MissionOptions(LINE3, mode="lockstep", bag="b")).options.nodes_per_process is Layout.ALL
    plan = check(MissionOptions(LINE3, mode="lockstep", bag="b", faults=["kill:uav_3@0.5"]))
    assert plan.options.nodes_per_process == 1 and [(f.kind, f.node, f.step) for f in plan.faults] == [
        ("kill", "uav_3", 50)]
    assert check(MissionOptions(LINE3)).scenario.name == "line3"


def test_missions_started_in_parallel_give_the_records_of_missions_run_one_by_one():
    options = [MissionOptions(LINE3, v) for v in ("no_ref", "ref_pd")]
    alone = [run(o) for o in options]
    together = run_parallel(options)
    assert [r.variant for r in together] == ["no_ref", "ref_pd"]
    assert [r.metrics for r in together] == [r.metrics for r in alone]
    mission = start(options[1])
    assert mission.wait(timeout=300).metrics == alone[1].metrics and mission.done()
    assert mission.record.metrics == alone[1].metrics


def test_the_worker_command_line_round_trips():
    args = WorkerArgs(nodes=("uav_1",), params_file="run/params.yaml", executor="events", intra_process=False,
                      rt_priority=5, kill_at=600)
    argv = args.argv()
    assert argv == ["--nodes", "uav_1", "--executor", "events", "--intra-process", "off", "--rt-priority", "5",
                    "--kill-at", "600", "--ros-args", "--params-file", "run/params.yaml"]
    parsed, ros_args = WorkerArgs.parse(argv)
    assert parsed == args and ros_args == ["--ros-args", "--params-file", "run/params.yaml"]
    paused = WorkerArgs(nodes=("uav_1", "uav_2"), pause_at=10, pause_s=0.5)
    standby = WorkerArgs(nodes=("uav_4",), standby=True)
    assert "--standby" in standby.argv() and WorkerArgs.parse(standby.argv())[0] == standby
    assert WorkerArgs.parse(paused.argv())[0] == paused
    spaced = WorkerArgs(nodes=("uav_1",), params_file="p.yaml", namespace="/fleet_a")
    argv = spaced.argv()
    assert argv[argv.index("--ros-args"):] == ["--ros-args", "--params-file", "p.yaml", "-r", "__ns:=/fleet_a"]
    assert WorkerArgs.parse(argv) == (spaced, ["--ros-args", "--params-file", "p.yaml", "-r", "__ns:=/fleet_a"])


def test_the_lines_between_orchestrator_and_worker_round_trip():
    assert command_line(Command.START, 12.5) == "START 12.500000"
    assert parse_command("TAKEOVER 599\n") == (Command.TAKEOVER, ["599"])
    assert parse_command(command_line(Command.LOST, "uav_1", "uav_2")) == (Command.LOST, ["uav_1", "uav_2"])
    assert parse_command("") is None and parse_command("HELLO") is None
    line = event_line(Event.READY, nodes=["uav_1"])
    assert json.loads(line) == {"event": "ready", "nodes": ["uav_1"]} and parse_event(line + "\n")["event"] == "ready"
    assert parse_event("a stray print") is None and parse_event("[1, 2]") is None


def test_cpu_per_step_is_each_processs_mission_cpu_over_the_steps():
    from uav_sim.app.graph import cpu_per_step

    reports = [{"node": "uav_1", "process_pid": 11, "mission_cpu_s": 1.2},
               {"node": "recorder", "process_pid": 12, "mission_cpu_s": 2.4},
               {"node": "formation_view", "process_pid": 12, "mission_cpu_s": 2.4},
               {"node": "uav_2", "process_pid": 13, "mission_cpu_s": None}]  # never reached its last step
    assert cpu_per_step(reports, 1200) == {"uav_1": 1.0, "recorder+formation_view": 2.0}
    assert cpu_per_step([{"node": "uav_1", "mission_cpu_s": 1.0}], 1200) is None  # an older worker's report
