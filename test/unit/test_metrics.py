"""Metric definitions on synthetic data where the answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONFIG
from uav_sim.analysis.metrics import adjacent_pairs, score, settle_time
from uav_sim.config.scenario import load_scenario


def test_settle_time():
    t = np.arange(11) * 0.1
    err = np.array([0, 0.5, 0.5, 0.2, 0.05, 0.3, 0.05, 0.01, 0.0, 0.0, 0.0])
    assert settle_time(t, err, 0.1) == (pytest.approx(0.6), True)
    assert settle_time(t, np.zeros(11), 0.1) == (0.0, True)
    assert settle_time(t, np.r_[np.zeros(10), 1.0], 0.1) == (pytest.approx(1.0), False)
    assert settle_time(t, err, 0.1, start=7) == (pytest.approx(0.7), True)


def test_adjacent_pairs_of_the_line_and_the_grid():
    line = load_scenario(CONFIG / "paper.yaml").formation
    # 1-2, 2-3, 3-4, 4-5, 5-6 in the paper's numbering
    assert adjacent_pairs(line) == [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]
    grid = load_scenario(CONFIG / "examples" / "grid9_pitch.yaml").formation
    assert len(adjacent_pairs(grid)) == 12


def _synthetic(offset: np.ndarray):
    s = load_scenario(CONFIG / "paper.yaml")
    k = 101
    t = np.arange(k) * 0.01
    xi = np.zeros((k, 6))
    r_d = np.tile(s.formation, (k, 1, 1))
    pos = r_d + offset
    zeros = np.zeros((k, 6))
    return s, score(t, pos, r_d, xi, xi, zeros, zeros, np.zeros(k, int), s.formation,
                    s.vehicle.packed(), disturbance_onset=0.5)


def test_constant_error_gives_known_costs():
    s, m = _synthetic(np.array([0.03, -0.04, 0.0]))
    assert m["J_total"] == pytest.approx(6 * 0.07 * 1.0)
    assert m["rms_error_m"] == pytest.approx(0.05)
    assert m["max_interval_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["min_separation_m"] == pytest.approx(0.8)
    assert m["accel_violation_s"] == 0 and m["qp_infeasible_steps"] == 0
    assert m["whole_time_s"] == 0.0 and m["whole_time_settled"]
    # 0.05 m > the 0.04 m recovery band (5 % of 0.8 m): never recovers
    assert m["recovery_time_s"] == pytest.approx(0.5) and not m["recovery_settled"]


def test_violation_is_counted_in_seconds():
    s = load_scenario(CONFIG / "paper.yaml")
    k = 51
    t = np.arange(k) * 0.01
    xi = np.zeros((k, 6))
    ddxi = np.zeros((k, 6))
    ddxi[11:21, 0] = 1.0  # 10 intervals asking 1 m/s^2 forward: more than g tan(0.05)
    r_d = np.tile(s.formation, (k, 1, 1))
    m = score(t, r_d, r_d, xi, xi, np.zeros((k, 6)), ddxi, np.zeros(k, int), s.formation,
              s.vehicle.packed())
    assert m["accel_violation_s"] == pytest.approx(0.10)
    assert m["max_accel_excess"] == pytest.approx(1.0 - 9.8 * np.tan(0.05))
