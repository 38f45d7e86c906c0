"""The braking governor: recursive feasibility against any demand, and what it costs the paper run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uav_reference_ctrl.governor import BrakingGovernor, plan_passes, step_within_limits
from uav_reference_ctrl.leader import ReferenceCtrlSettings, VirtualLeader
from uav_reference_ctrl.qp import STATUS_SLOWED, STATUS_UNCERTIFIED
from uav_sim.config.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"
MARGIN = 0.3


def _vehicle(name: str) -> np.ndarray:
    return load_scenario(CONFIG / ("paper.yaml" if name == "drones2024" else "thesis.yaml")).vehicle.packed()


def _box(rng: np.random.Generator) -> np.ndarray:
    """The 8 vertices of a random box containing the origin (what max-distance consensus gives)."""
    hi, lo = rng.uniform(0.0, 4.0, 3), -rng.uniform(0.0, 4.0, 3)
    flat = rng.integers(0, 3)
    hi[flat] = lo[flat] = 0.0 if rng.random() < 0.5 else hi[flat]  # planar or line formations too
    pts = np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])
    return np.unique(pts, axis=0)


@pytest.mark.parametrize("vehicle", ["drones2024", "petit2016"])
@pytest.mark.parametrize("seed", range(6))
def test_no_demand_can_push_it_out_of_the_limits(vehicle, seed):
    """Adversarial candidates (up to 20 m/s^2 and rad/s^2, switching at random) from rest: every
    applied step is within the shrunk limits and a certified plan exists after every step."""
    rng = np.random.default_rng(seed)
    p = _vehicle(vehicle)
    pts = _box(rng)
    gov = BrakingGovernor(p, 0.01, True, True, MARGIN)
    xi, dxi = np.zeros(6), np.zeros(6)
    xi[3:] = rng.uniform(-0.5, 0.5, 3)
    u_cand = np.zeros(6)
    slowed = 0
    for _ in range(600):
        if rng.random() < 0.1:
            u_cand = rng.normal(size=6) * rng.choice([0.5, 3.0, 20.0])
        u, was_slowed = gov.filter(xi, dxi, u_cand, pts)
        slowed += was_slowed
        assert gov.certified
        assert step_within_limits(xi, dxi, u, pts, p, True, True, MARGIN)
        xi += 0.01 * dxi + 0.5 * 0.01**2 * u
        dxi += 0.01 * u
    assert slowed > 0  # the demands were beyond the limits: the test exercised the filter


def test_a_certified_plan_really_brakes_within_the_limits():
    """plan_passes against an independent step-by-step replay of the plan it certifies."""
    from uav_reference_ctrl.accel_model import point_accelerations
    from uav_reference_ctrl.limits import shrink
    from uav_sim.core.vehicle import limits_at

    s = load_scenario(CONFIG / "paper.yaml")
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(200):
        pts = _box(rng)
        xi = rng.normal(size=6) * 0.3
        dxi = np.concatenate([rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.08])
        steps = int(rng.choice([5, 20, 80]))
        if not plan_passes(xi, dxi, np.zeros(6), steps, 0.01, pts, s.vehicle.packed(), True, True, MARGIN):
            continue
        checked += 1
        x, v = xi.copy(), dxi.copy()
        for k in range(steps + 2):  # the first input, the plan, then cruise
            remaining = max(steps - k + 1, 0) if k > 0 else None
            u = np.zeros(6)
            if remaining:
                u[3:] = -v[3:] / (remaining * 0.01)
            acc, vel = point_accelerations(x, v, u, pts)
            a_pos, a_neg = limits_at(vel, s.vehicle)
            for q in range(pts.shape[0]):
                for c in range(3):
                    lo, hi = shrink(a_neg[q, c], a_pos[q, c], MARGIN)
                    assert lo - 1e-9 <= acc[q, c] <= hi + 1e-9
            x += 0.01 * v + 0.5e-4 * u
            v += 0.01 * u
        assert np.abs(v[3:]).max() < 1e-12  # stopped rotating
    assert checked > 20


def test_a_larger_box_that_the_plan_does_not_cover_is_flagged():
    """Extreme points that grow under a fast rotation: the old plan no longer holds."""
    p = _vehicle("drones2024")
    gov = BrakingGovernor(p, 0.01, True, True, MARGIN)
    small = np.array([[0.0, 0.5, 0.0], [0.0, -0.5, 0.0]])
    xi, dxi = np.zeros(6), np.zeros(6)
    u_cand = np.zeros(6)
    u_cand[3] = 3.0
    for _ in range(100):
        u, _ = gov.filter(xi, dxi, u_cand, small)
        xi += 0.01 * dxi + 0.5e-4 * u
        dxi += 0.01 * u
    assert gov.certified and dxi[3] > 0.3
    gov.filter(xi, dxi, u_cand, small * 20)  # a 20 m line rolling at that rate: no plan can brake it
    assert not gov.certified and gov.uncertified_steps == 1


def test_qp1_stays_the_papers_qp_and_brake_reports_its_slowed_steps():
    s = load_scenario(CONFIG / "paper.yaml")
    results = {}
    for governor in ("qp1", "brake"):
        settings = ReferenceCtrlSettings(governor=governor)
        vl = VirtualLeader(settings, s.vehicle.packed(), np.zeros(6))
        zeta = np.concatenate([s.formation.max(axis=0), s.formation.min(axis=0)])
        xi_r, dxi_r, ddxi_r = s.reference.sample(np.arange(s.steps + 1) * s.dt)
        statuses = [vl.step(s.dt, xi_r[k], dxi_r[k], ddxi_r[k], zeta).status for k in range(600)]
        results[governor] = statuses
    assert STATUS_SLOWED not in results["qp1"] and STATUS_UNCERTIFIED not in results["qp1"]
    assert STATUS_SLOWED in results["brake"] and STATUS_UNCERTIFIED not in results["brake"]
