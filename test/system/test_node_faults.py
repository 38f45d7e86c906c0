"""A UAV node killed, respawned or silent mid-mission, in lockstep and in realtime.

A killed UAV is dropped by the clock (lockstep) or left out by its neighbours once silent
(realtime); with `--respawn` its warm standby rejoins from its neighbours' state and the
formation closes again. Realtime runs on a machine too slow to hold 100 Hz skip, saying why.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import LINE3, PAPER, CliRun, bag_steps, run_cli, run_cli_process
from uav_sim.config.scenario import load_scenario
from uav_sim.core.plan import mission_plan


def _skip_if_starved(result: Path, faulted: set[str]) -> None:
    """A realtime run whose nodes that were not faulted missed more than 5 % of their 100 Hz
    periods says nothing about the fault it tested (the formation starves with or without it).
    A paused node's own missed periods (its pause) and a killed node's are not the machine's.
    result: the run's result.json (its per-node reports)."""
    reports = json.loads(result.read_text())["reports"] if result.exists() else []
    shares = [r["missed_periods"] / max(1, r["steps"]) for r in reports
              if r.get("missed_periods") is not None and r.get("node") not in faulted]
    worst = 100.0 * max(shares, default=0.0)
    if worst > 5.0:
        pytest.skip(f"this machine missed {worst:.1f} % of the 100 Hz periods in a node that was not faulted: "
                    "too slow to judge a realtime fault run")


def _flown(r: CliRun) -> None:
    """The mission flew to the end and was scored: exit 0, or exit 1 for a run its health
    checks flag (with the record saying so and one warning line), never a failed mission.

    Realtime fault runs on a slow 2-core host can lose the formation after a pause or a
    respawn (a node that resumes flies its missed steps one by one); the health checks now
    say so where the run used to exit 0 silently.
    """
    record = r.record
    assert record is not None, r.err[-600:]
    if r.code == 1:
        assert record["healthy"] is False and record["health"], record
        assert [line for line in r.err.splitlines() if "warning: unhealthy run" in line], r.err[-600:]
    else:
        assert r.code == 0, r.err[-600:]


@pytest.mark.slow
def test_a_killed_uav_neither_hangs_the_mission_nor_crashes_its_neighbours(no_strays, tmp_path):

    bag = no_strays
    record = run_cli_process(["run", "--config", PAPER, "--mode", "lockstep", "--bag", bag, "--fault", "kill:uav_4@6.0",
                              "--json"]).ok().record
    assert record["dropped"] == {"uav_4": 600} and record["scored_uavs"] == 5
    assert record["recorded_pct"] == 100.0  # of what the surviving nodes reported sending
    reports = {r["node"]: r for r in json.loads((tmp_path / "bag.run" / "result.json").read_text())["reports"]}
    assert "uav_4" not in reports  # SIGKILL: no report, like a crash
    s = load_scenario(PAPER)
    hearers = {p.name for p in mission_plan(s, "lockstep") if p.role == "uav" and "/uav_4/consensus" in p.subscribes}
    for name in hearers:
        assert reports[name]["dropped_sources"] == {"uav_4": 600} and reports[name]["steps"] == s.steps
    steps = bag_steps(bag, round(s.dt * 1e9))
    for kind in ("state", "consensus", "maxdist", "desired"):
        assert sorted(steps[f"/uav_4/{kind}"]) == list(range(600))  # everything it sent before the kill
        assert sorted(steps[f"/uav_1/{kind}"]) == list(range(s.steps + 1))
    for key in ("J_total", "final_error_m", "min_separation_m"):
        assert np.isfinite(record[key]), key
    assert record["final_task_error_m"] > 1.0  # uav_5 lost its only neighbour: the formation stays broken
    assert record["gaps"] == {"uav_4": [[600, s.steps]]}
    _scores_offline_as_the_run(bag, record)


def _scores_offline_as_the_run(bag: Path, record: dict) -> None:
    """`uav-formation score` on a fault's bag: the run's own metrics and gaps, from the bag alone."""
    from uav_sim.app.record import metric_keys

    offline = run_cli_process(["score", bag, "--json"])
    assert offline.code in (0, 1) and offline.record is not None, offline.err[-600:]
    assert {k: offline.record[k] for k in metric_keys()} == {k: record[k] for k in metric_keys()}
    assert offline.record["gaps"] == record["gaps"] and offline.record["scored_uavs"] == record["scored_uavs"]


def _steps_of(bag) -> dict[str, list[int]]:

    return bag_steps(bag, round(load_scenario(PAPER).dt * 1e9))


def _consensus_at(bag, topic: str, step: int) -> tuple[np.ndarray, np.ndarray]:

    for k, m in bag_steps(bag, round(load_scenario(PAPER).dt * 1e9), with_messages=True).get(topic, []):
        if k == step:
            return np.array(m.position), np.array(m.velocity)
    raise AssertionError(f"{topic} has no step {step}")


@pytest.mark.slow
def test_a_respawned_uav_rejoins_from_its_neighbours_and_the_formation_recovers(no_strays, tmp_path):
    """kill:uav_4@6 --respawn (lockstep): the clock drops uav_4, holds before step 700 until
    its warm standby has taken over; uav_4 publishes again from step 700 with the neighbours' consensus
    state (not xi_r(0)), its neighbours take it back at step 701, and the formation that the
    kill alone leaves broken (uav_5's only neighbour was uav_4) closes again."""
    bag = no_strays
    record = run_cli_process(["run", "--config", PAPER, "--mode", "lockstep", "--bag", bag, "--fault", "kill:uav_4@6.0",
                              "--respawn", "--json"]).ok().record
    assert record["dropped"] == {"uav_4": 600}
    newcomer_log = tmp_path / "bag.run" / "logs" / "uav_4_(standby).log"
    assert record["respawned"]["uav_4"]["rejoin_step"] == 700, (record["fault_events"], newcomer_log.read_text())
    assert record["respawned"]["uav_4"]["state_from_step"] == 599
    # the formation closes again; uav_4 comes back from 3 m below its place in the climbing vertical
    # line, and the safety filter holds its closing speed on uav_6 to what the horizontal authority
    # could brake (docs/DESIGN.md, safety filter): 0.62 m to go at 12 s, 0.006 m with the filter off
    assert record["final_task_error_m"] < 0.1 and record["respawned"]["uav_4"]["final_task_error_m"] < 1.0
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
    # the same mission when the standby takes over before the clock even drops uav_4 (a long
    # node timeout): the clock then never holds, and the run is still the same to the last bit
    again = run_cli_process(["run", "--config", PAPER, "--mode", "lockstep", "--bag", tmp_path / "bag5",
                             "--fault", "kill:uav_4@6.0", "--respawn", "--node-timeout", "5", "--json"]).ok().record
    assert again["J_total"] == record["J_total"] and again["respawned"] == record["respawned"]
    assert record["gaps"] == {"uav_4": [[600, 699]]}
    _scores_offline_as_the_run(bag, record)


@pytest.mark.slow
def test_a_respawned_uav_rejoins_a_realtime_mission(no_strays, tmp_path):
    """In realtime with --respawn-after 0 the standby rejoins at the first tick after it took
    over, from the state its UAV was killed in (step 399), and flies back into its place."""
    r = run_cli_process(["run", "--config", PAPER, "--mode", "realtime", "--bag", no_strays,
                         "--fault", "kill:uav_4@4.0", "--respawn", "--respawn-after", "0", "--set", "duration=12",
                         "--json"])
    _skip_if_starved(tmp_path / "bag.run" / "result.json", {"uav_4"})
    _flown(r)
    record = r.record
    back = record["respawned"]["uav_4"]
    assert back["state_from_step"] == 399, back
    assert 400 <= back["rejoin_step"] <= 1200 and back["back_after_kill_s"] > 0, back  # reported (benchmarks: speed)
    assert back["final_task_error_m"] < 0.5 and record["recorded_pct"] == 100.0, back  # it flew back
    reports = {r["node"]: r for r in json.loads((tmp_path / "bag.run" / "result.json").read_text())["reports"]}
    assert reports["uav_4"]["took_over"]["state_step"] == 399
    # its neighbours leave a source out once it is STALE_STEPS silent: a standby back sooner was
    # never left out; one back later was, and was taken back (near the bound, either may happen)
    from uav_sim.core.inbox import STALE_STEPS

    silent = back["rejoin_step"] - 400
    for name in ("uav_5", "uav_6"):
        kinds = [e[2] for e in reports[name]["source_events"] if e[1] == "uav_4"]
        if silent < STALE_STEPS - 5:
            assert "dropped" not in kinds, (silent, kinds)
        elif silent > STALE_STEPS + 5 or kinds:
            assert kinds and kinds[0] == "dropped" and kinds[-1] == "restored", (silent, kinds)


@pytest.mark.parametrize("extra, message", [
    (["--respawn"], "nothing to respawn"),
    (["--respawn", "--fault", "kill:virtual_leader@1"], "only UAV nodes rejoin"),
    (["--respawn", "--fault", "kill:uav_1@1.5", "--respawn-after", "1"], "after the end of the mission"),
    (["--respawn", "--fault", "kill:uav_1@1", "--respawn-after", "0.01"], "at least 2 steps"),
    (["--fault", "kill:uav_1@1", "--fault", "kill:uav_1@1.5"], "one fault of each kind per node"),
])
def test_bad_respawn_options_exit_2(extra, message, capsys, tmp_path):
    code, _, err = run_cli(["run", "--config", LINE3, "--mode", "lockstep", "--bag", tmp_path / "bag", *extra], capsys)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_realtime_neighbours_leave_out_a_silent_uav_and_take_it_back(no_strays, tmp_path):
    """Realtime has no clock to time out: a neighbour silent for STALE_STEPS is left out of
    the sums and taken back when it publishes again (a pause); a killed one stays out."""
    from uav_sim.ros.nodes.mission_node import STALE_STEPS

    s = load_scenario(PAPER)
    plan = [p for p in mission_plan(s, "realtime") if p.role == "uav"]
    hearers_of = {u: {p.name for p in plan if f"/{u}/consensus" in p.subscribes} for u in ("uav_1", "uav_4")}
    r = run_cli_process(["run", "--config", PAPER, "--mode", "realtime", "--bag", no_strays,
                         "--fault", "pause:uav_1@3.0+1.5", "--fault", "kill:uav_4@6.0", "--json"])
    _skip_if_starved(tmp_path / "bag.run" / "result.json", {"uav_1", "uav_4"})
    _flown(r)
    record = r.record
    assert record["killed"] == ["uav_4"] and record["recorded_pct"] == 100.0
    # uav_1 replays the steps it missed (pause-as-rejoin is off in the nodes): only uav_4 has a gap
    assert record["gaps"] == {"uav_4": [[600, s.steps]]} and record["scored_uavs"] == 5
    _scores_offline_as_the_run(no_strays, record)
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
