"""The delayed in-process run (uav_sim.engine.delayed): the nodes' arithmetic with late links."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PAPER
from uav_sim.analysis.metrics import METRIC_KEYS, score_scenario
from uav_sim.app.inproc import run_inproc
from uav_sim.config.variants import load_variant
from uav_sim.engine.delayed import run_delayed


def _score(s, r) -> dict:
    t = np.arange(s.steps + 1) * s.dt
    return score_scenario(s, t, r["pos"], r["r_d"], r["xi_r"], r["xi_c"], r["dxi_c"], r["ddxi_c"], r["qp_status"])


def test_without_delay_it_is_the_engine_to_the_last_bit():
    s, _ = load_variant(str(PAPER), "ref_pd", [], None)
    got = _score(s, run_delayed(s, 0))
    want = run_inproc(str(PAPER), "ref_pd", [], None)
    for key in METRIC_KEYS:
        assert got[key] == want[key], key


@pytest.mark.slow
def test_late_messages_used_as_they_are_fly_and_moved_along_their_rates_diverge():
    """20 ms late links at the default kappa 5: the formation flies and lags (task error grows
    with the delay); moving each late xi_j forward along xi_j' instead diverges at 10 ms."""
    s, _ = load_variant(str(PAPER), "ref_pd", [], None)
    held = _score(s, run_delayed(s, 2))
    assert held["J_total"] < 3.0 and 0.1 < held["final_task_error_m"] < 1.0, held
    assert held["final_task_error_m"] > _score(s, run_delayed(s, 1))["final_task_error_m"]
    moved = _score(s, run_delayed(s, 1, extrapolate_after=0))
    assert not moved["J_total"] < 1e3, moved["J_total"]


def test_a_negative_delay_is_refused():
    s, _ = load_variant(str(PAPER), "ref_pd", [], None)
    with pytest.raises(ValueError, match=">= 0"):
        run_delayed(s, -1)
