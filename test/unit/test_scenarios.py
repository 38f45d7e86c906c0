"""Every shipped scenario: ref_pd keeps the limits, no_ref does not; the CLI's run and compare output."""

from __future__ import annotations

import json

import pytest

from conftest import CONFIG, PAPER, run_cli_process
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc

SCENARIOS = ["paper.yaml", "thesis.yaml", "examples/cube8_yaw_pitch.yaml", "examples/grid9_pitch.yaml"]


@pytest.mark.slow
@pytest.mark.parametrize("config", SCENARIOS)
def test_reference_controller_keeps_the_formation_inside_the_limits(config):
    ref = run_inproc(str(CONFIG / config), "ref_pd", [], None)
    free = run_inproc(str(CONFIG / config), "no_ref", [], None)
    assert ref["accel_violation_s"] <= 0.05
    assert ref["min_separation_m"] >= 0.2
    assert ref["J_total"] <= free["J_total"] / 3
    assert ref["qp_infeasible_steps"] == 0
    assert free["accel_violation_s"] > 1.0  # the uncorrected reference asks for too much


def test_paper_variants_order_as_in_the_paper():
    cfg = str(CONFIG / "paper.yaml")
    r = {v: run_inproc(cfg, v, [], None) for v in ("no_ref", "ref_pd")}
    assert r["ref_pd"]["recovery_time_s"] < r["no_ref"]["recovery_time_s"]
    assert r["ref_pd"]["max_interval_error_m"] < r["no_ref"]["max_interval_error_m"]


@pytest.mark.slow
def test_proposed_without_a_tuned_file_is_ref_pd():
    cfg = str(CONFIG / "thesis.yaml")  # no `tuned:` key
    a, b = run_inproc(cfg, "proposed", [], None), run_inproc(cfg, "ref_pd", [], None)
    assert a["J_total"] == b["J_total"] and a["tuned"] is None


@pytest.mark.slow
def test_shipped_tuned_file_beats_hand_gains_on_the_tuning_objective():
    from uav_sim.tuning.search import objective

    cfg = str(CONFIG / "paper.yaml")
    proposed, ref = run_inproc(cfg, "proposed", [], None), run_inproc(cfg, "ref_pd", [], None)
    assert proposed["tuned"].endswith("tuned/paper.yaml")
    assert objective(proposed) < objective(ref)


@pytest.mark.slow
def test_proposed_reads_a_tuned_file(tmp_path):
    tuned = tmp_path / "tuned.yaml"
    tuned.write_text("params:\n  consensus.kappa: 8.0\n  reference_ctrl.kp: 2.0\n")
    cfg = str(CONFIG / "paper.yaml")
    a = run_inproc(cfg, "proposed", [], str(tuned))
    b = run_inproc(cfg, "ref_pd", ["consensus.kappa=8.0", "reference_ctrl.kp=2.0"], None)
    assert a["tuned"] == str(tuned)
    assert a["J_total"] == b["J_total"]


@pytest.mark.slow
def test_run_json_prints_exactly_one_object():
    proc = run_cli_process(["run", "--config", PAPER, "--variant", "ref_pd", "--mode", "inproc", "--json"]).ok()
    lines = proc.out.strip().splitlines()
    assert len(lines) == 1
    record = json.loads(lines[0])
    for key in (*METRIC_KEYS, "variant", "mode", "n_uavs", "steps", "wall_s"):
        assert key in record
    assert record["variant"] == "ref_pd" and record["mode"] == "inproc"
    assert record["n_uavs"] == 6 and record["steps"] == 1200
    inproc = run_inproc(str(CONFIG / "paper.yaml"), "ref_pd", [], None)  # the printed metrics are the run's
    for key in METRIC_KEYS:
        assert record[key] == pytest.approx(inproc[key], abs=1e-12), key


@pytest.mark.slow
def test_compare_prints_the_table_with_paper_columns():
    out = run_cli_process(["compare", "--config", PAPER, "--quiet"]).ok().out
    for v in ("traditional", "no_ref", "ref_pd", "proposed", "leader_follower"):
        assert f"| {v} |" in out
    assert "paper whole (s)" in out and "| 10 | 2.98 | 0.65 |" in out


def test_overrides_reach_into_a_named_vehicle_preset():
    cfg = str(CONFIG / "paper.yaml")
    plain = run_inproc(cfg, "no_ref", [], None)
    literal = run_inproc(cfg, "no_ref", ["vehicle.gains.accel_feedforward=false",
                                         "vehicle.gains.velocity_feedforward=false"], None)
    # DESIGN.md's literal controller (damping on -v, no feed-forward) lags a moving set-point
    assert literal["J_total"] > 2 * plain["J_total"]


@pytest.mark.parametrize("variant", ["ref_pd", "leader_follower", "traditional"])
def test_scenario_round_trips_through_its_canonical_file(tmp_path, variant):
    from uav_sim.config.scenario import dump_scenario, load_scenario
    from uav_sim.config.variants import load_variant
    from uav_sim.engine.inproc import run

    s, _ = load_variant(CONFIG / "paper.yaml", variant, ["duration=1.0", "vehicle.gains.k1z=90"])
    again = load_scenario(dump_scenario(s, tmp_path / "resolved.yaml"))
    assert again.vehicle == s.vehicle and again.law == s.law and again.steps == s.steps
    assert (run(again).pos == run(s).pos).all()


@pytest.mark.slow
def test_tuned_file_does_not_lose_more_elsewhere_than_it_gains():
    """The shipped tuned file was tuned on the paper scenario only; on scenarios it never saw it
    may lose, but by less than it gains on its own."""
    from pathlib import Path

    from uav_sim.config.variants import read_tuned
    from uav_sim.tuning.search import evaluate

    params = read_tuned(Path(CONFIG / "tuned" / "paper.yaml"))
    gain = evaluate([str(CONFIG / "paper.yaml")], None) - evaluate([str(CONFIG / "paper.yaml")], params)
    assert gain > 0
    others = ["thesis.yaml"] + sorted(f"examples/{p.name}" for p in (CONFIG / "examples").glob("*.yaml"))
    assert len(others) >= 5  # every shipped scenario but the training one
    for other in others:
        cfg = [str(CONFIG / other)]
        assert evaluate(cfg, None) - evaluate(cfg, params) > -gain, other
