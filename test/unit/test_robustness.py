"""Scenarios a user might write, drawn at random: the reference controller's variants must not
diverge, leave the limits or bring two UAVs closer than the floor (benchmarks/robustness.py
runs the same check on 300 of them)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from uav_sim.analysis.metrics import score_trajectory
from uav_sim.config.draws import draw_scenarios
from uav_sim.config.scenario import load_scenario, merge_overrides, parse_scenario
from uav_sim.config.variants import read_tuned
from uav_sim.engine.inproc import run

pytestmark = pytest.mark.slow  # about 40 flights of drawn scenarios: a minute or more in all

ROOT = Path(__file__).resolve().parents[2]
REGRESSION = Path(__file__).resolve().parents[1] / "data" / "regression"
TUNED = read_tuned(ROOT / "config" / "tuned" / "paper.yaml")
DRAWS = draw_scenarios(seed=2026, count=20, sizes=(4, 10))


def _fly(doc: dict, source: str, variant: str) -> dict:
    data = copy.deepcopy(doc)
    overrides = {"consensus.law": "ren", "reference_ctrl.enabled": True}
    if variant == "proposed":
        overrides = {**TUNED, **overrides}
    merge_overrides(data, overrides, source)
    s = parse_scenario(data, source, ROOT / "config")
    with np.errstate(all="ignore"):
        return score_trajectory(run(s, variant))


def _assert_sound(m: dict, what: str) -> None:
    """No divergence (benchmarks/robustness.py's definition), no limit left, no breach."""
    assert np.isfinite(m["J_total"]) and m["final_error_m"] <= 1.0 and m["max_error_m"] <= 10.0, (what, m)
    assert m["accel_violation_s"] == 0.0 and m["max_accel_excess"] == 0.0, (what, m)
    assert m["min_separation_m"] >= 0.2, (what, m)
    assert m["qp_infeasible_steps"] == 0, (what, m)


@pytest.mark.parametrize("index", range(len(DRAWS)))
def test_ref_pd_flies_every_drawn_scenario_soundly(index):
    doc, meta = DRAWS[index]
    _assert_sound(_fly(doc, meta["name"], "ref_pd"), meta)


@pytest.mark.parametrize("index", range(0, len(DRAWS), 2))
def test_proposed_flies_drawn_scenarios_soundly(index):
    doc, meta = DRAWS[index]
    _assert_sound(_fly(doc, meta["name"], "proposed"), meta)


@pytest.mark.parametrize("path", sorted(REGRESSION.glob("*.yaml")), ids=lambda p: p.stem)
def test_worst_cases_found_stay_fixed(path):
    """Scenarios on which the paper's QP left the limits or the paper's law diverged."""
    from uav_sim.config.scenario import load_raw

    doc = load_raw(path)
    for variant in ("ref_pd", "proposed"):
        _assert_sound(_fly(doc, str(path), variant), (path.name, variant))


def test_the_regression_set_is_there_and_failed_before():
    """Each kept scenario did fail with the paper's QP and the paper's law (else it guards nothing)."""
    paths = sorted(REGRESSION.glob("*.yaml"))
    assert len(paths) >= 4
    for path in paths:
        s = load_scenario(path, ["reference_ctrl.governor=qp1", "consensus.rate_self_weight=0"],
                          allow_unstable=True)
        with np.errstate(all="ignore"):
            m = score_trajectory(run(s, "ref_pd"))
        failed = (not m["final_error_m"] <= 1.0 or not m["max_error_m"] <= 10.0 or m["accel_violation_s"] > 0
                  or m["min_separation_m"] < 0.2 or m["qp_infeasible_steps"] > 0)
        assert failed, (path.name, m)
