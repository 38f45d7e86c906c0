"""Quadrotor model, local controller and acceleration limits (DESIGN.md section 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import CONFIG
from uav_sim.config.scenario import load_scenario
from uav_sim.core.vehicle import (
    P_FMAX,
    P_G,
    P_MASS,
    VehicleParams,
    control_corrected,
    control_inputs,
    hover_state,
    limits_at,
    nominal_accel,
    step_vehicles,
)

PRESETS = ["paper.yaml", "thesis.yaml"]


def vehicle_of(config: str) -> VehicleParams:
    return load_scenario(CONFIG / config).vehicle


def simulate(params: VehicleParams, target: np.ndarray, seconds: float, dt: float = 0.01):
    p = params.packed()
    s = hover_state(np.zeros(3))[None].copy()
    r_d, v_d, a_d = target[None].astype(float), np.zeros((1, 3)), np.zeros((1, 3))
    u, cmd = np.zeros((1, 4)), np.zeros((1, 3))
    hist = []
    for _ in range(int(round(seconds / dt))):
        step_vehicles(s, r_d, v_d, a_d, p, dt, 4, u, cmd)
        hist.append(s[0].copy())
    return np.array(hist)


@pytest.mark.parametrize("config", PRESETS)
def test_hover_is_an_equilibrium(config):
    params = vehicle_of(config)
    traj = simulate(params, np.zeros(3), 5.0)
    assert np.abs(traj).max() < 1e-12


@pytest.mark.parametrize("config", PRESETS)
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_step_response_settles_without_steady_error(config, axis):
    params = vehicle_of(config)
    target = np.zeros(3)
    target[axis] = 0.5
    traj = simulate(params, target, 12.0)
    err = np.abs(traj[:, axis] - 0.5)
    settled = np.flatnonzero(err > 0.02)
    assert settled.size and settled[-1] * 0.01 < 8.0, "did not settle within 2 cm in 8 s"
    assert err[-1] < 1e-3
    for other in (a for a in range(3) if a != axis):
        # tilting costs a little lift until the altitude loop catches up; x and y stay decoupled
        limit = 1e-3 if other == 2 else 1e-12
        assert np.abs(traj[:, other]).max() < limit
    assert traj[:, axis].max() < 0.5 * 1.25  # overshoot below 25 %


@pytest.mark.parametrize("config", PRESETS)
def test_saturation_always_holds(config):
    params = vehicle_of(config)
    p = params.packed()
    rng = np.random.default_rng(0)
    u, cmd = np.zeros(4), np.zeros(3)
    for _ in range(5000):
        s = rng.normal(0.0, [5, 5, 5, 3, 3, 3, 0.3, 0.3, 0.3, 2, 2, 2])
        control_inputs(s, rng.normal(0, 10, 3), rng.normal(0, 5, 3), rng.normal(0, 5, 3), p, u, cmd)
        assert 0.0 <= u[0] <= p[P_FMAX]
        assert abs(cmd[1]) <= params.tilt_max[0] + 1e-15
        assert abs(cmd[0]) <= params.tilt_max[1] + 1e-15
    # and along a hard manoeuvre the attitude loop keeps the angles near the limits
    traj = simulate(params, np.array([30.0, -30.0, 5.0]), 6.0)
    assert np.abs(traj[:, 6:8]).max() <= max(params.tilt_max) * 1.1


@pytest.mark.parametrize("config", PRESETS)
def test_limits_equal_closed_forms(config):
    params = vehicle_of(config)
    m, g = params.mass, params.gravity
    th, ph = params.tilt_max
    a_pos, a_neg = limits_at(np.zeros(3), params)
    assert a_pos[0] == pytest.approx(g * math.tan(0.05))
    assert a_pos[0] == pytest.approx(g * math.tan(th))
    assert a_pos[1] == pytest.approx(g * math.tan(ph) / math.cos(th))
    assert a_pos[2] == pytest.approx(params.f_max / m - g)
    np.testing.assert_allclose(a_neg, [-a_pos[0], -a_pos[1], -g])
    v = np.array([1.5, -2.0, 3.0])
    a_pos_v, a_neg_v = limits_at(v, params)
    k = np.array(params.drag)
    drag = k * v if params.drag_model == "linear" else k * np.abs(v) * v
    np.testing.assert_allclose(a_pos_v, a_pos - drag / m)
    np.testing.assert_allclose(a_neg_v, a_neg - drag / m)


def test_presets_match_their_sources():
    paper, thesis = vehicle_of("paper.yaml"), vehicle_of("thesis.yaml")
    assert (paper.mass, paper.gravity, paper.drag, paper.drag_model) == (1.5, 9.8, (0.15, 0.15, 0.30), "linear")
    assert paper.f_max == pytest.approx(4 * 5.35)  # per-rotor reading of the paper's 5.35 N
    assert paper.f_max > paper.mass * paper.gravity
    assert (thesis.mass, thesis.gravity, thesis.drag_model) == (0.45, 9.81, "quadratic")
    assert thesis.f_max == pytest.approx(5.2245)
    a_pos, a_neg = limits_at(np.zeros(3), paper)  # at rest: g tan(0.05) either way horizontally
    assert a_pos[0] == pytest.approx(0.4904, abs=1e-4) and a_neg[0] == pytest.approx(-0.4904, abs=1e-4)


@pytest.mark.parametrize("config", PRESETS)
def test_a_safety_correction_is_added_to_the_saturated_command(config):
    """da = 0 leaves every bit of control_inputs; da shifts the commanded acceleration by da."""
    params = vehicle_of(config)
    p = params.packed()
    rng = np.random.default_rng(3)
    u0, c0, u1, c1, a0 = np.zeros(4), np.zeros(3), np.zeros(4), np.zeros(3), np.zeros(3)
    for _ in range(500):
        s = rng.normal(0.0, [5, 5, 5, 3, 3, 3, 0.03, 0.03, 0.3, 2, 2, 2])
        r_d, v_d, a_d = rng.normal(0, 0.3, 3), rng.normal(0, 0.3, 3), rng.normal(0, 0.3, 3)
        control_inputs(s, r_d, v_d, a_d, p, u0, c0)
        control_corrected(s, r_d, v_d, a_d, p, np.zeros(3), u1, c1)
        assert u1.tobytes() == u0.tobytes() and c1.tobytes() == c0.tobytes()
        nominal_accel(s, r_d, v_d, a_d, p, a0)
        assert a0[0] == pytest.approx(p[P_G] * c0[1]) and a0[1] == pytest.approx(-p[P_G] * c0[0])
        da = np.array([0.01, -0.02, 0.3])
        control_corrected(s, r_d, v_d, a_d, p, da, u1, c1)
        tilt = np.cos(s[7]) * np.cos(s[6])
        want_theta = np.clip(c0[1] + da[0] / p[P_G], -params.tilt_max[0], params.tilt_max[0])
        assert c1[1] == pytest.approx(want_theta, abs=1e-15)
        assert u1[0] == pytest.approx(np.clip(u0[0] + p[P_MASS] * da[2] / tilt, 0, p[P_FMAX]))
