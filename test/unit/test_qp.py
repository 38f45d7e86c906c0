"""QP correction: feasible solutions meet every constraint, inactive gives zero, infeasible is flagged."""

from __future__ import annotations

import numpy as np
from pytest import approx as pytest_approx

from conftest import CONFIG
from uav_reference_ctrl.leader import ReferenceCtrlSettings, VirtualLeader
from uav_reference_ctrl.qp import STATUS_INACTIVE, STATUS_RELAXED, STATUS_SOLVED, CorrectionQP
from uav_sim.config.scenario import load_scenario


def test_feasible_qp_meets_every_constraint():
    rng = np.random.default_rng(5)
    qp = CorrectionQP(np.array([1, 2, 3, 1, 1, 0.5]), 24)
    for _ in range(200):
        g = rng.normal(size=(24, 6))
        c_feasible = rng.normal(size=6)
        centre = g @ c_feasible
        lo, hi = centre - rng.uniform(0.05, 1, 24), centre + rng.uniform(0.05, 1, 24)
        res = qp.solve(g, lo, hi)
        assert res.status == STATUS_SOLVED
        a = g @ res.c_a
        assert np.all(a >= lo - 1e-5) and np.all(a <= hi + 1e-5)
        # optimal: no feasible point with a smaller weighted norm along the segment to 0
        w = np.array([1, 2, 3, 1, 1, 0.5])
        for s in (0.9, 0.5):
            c = s * res.c_a
            inside = np.all(g @ c >= lo - 1e-9) and np.all(g @ c <= hi + 1e-9)
            assert not inside or c @ (w * c) >= res.c_a @ (w * res.c_a) - 1e-6


def test_zero_correction_when_zero_is_feasible():
    rng = np.random.default_rng(6)
    qp = CorrectionQP(np.ones(6), 6)
    g = rng.normal(size=(6, 6))
    res = qp.solve(g, -np.ones(6), np.ones(6))
    assert res.status == STATUS_SOLVED
    np.testing.assert_allclose(res.c_a, 0, atol=1e-6)


def test_infeasible_qp_is_relaxed_flagged_and_does_not_raise():
    qp = CorrectionQP(np.ones(6), 6)
    g = np.zeros((6, 6))
    g[:, 0] = 1.0
    lo = np.array([1.0, -1, -1, -1, -1, -1])
    hi = np.array([2.0, 1, 1, 1, 1, 1])
    lo[1], hi[1] = -3.0, -2.0  # x must be both in [1, 2] and in [-3, -2]
    res = qp.solve(g, lo, hi)
    assert res.status == STATUS_RELAXED
    assert np.all(np.isfinite(res.c_a))
    assert -2.0 <= res.c_a[0] <= 1.0  # least-violation compromise between the two
    ok = qp.solve(g, -np.ones(6), np.ones(6))  # the solver recovers for the next step
    assert ok.status == STATUS_SOLVED


def _leader(settings: ReferenceCtrlSettings) -> VirtualLeader:
    params = load_scenario(CONFIG / "paper.yaml").vehicle.packed()
    return VirtualLeader(settings, params, np.zeros(6))


def test_leader_needs_no_correction_far_from_limits():
    vl = _leader(ReferenceCtrlSettings())
    zeta = np.array([0, 2, 0, 0, -2, 0.0])
    out = vl.step(0.01, np.zeros(6), np.zeros(6), np.array([0.05, 0, 0.2, 0, 0, 0]), zeta)
    assert out.status == STATUS_INACTIVE and vl.qp_solves == 0
    np.testing.assert_array_equal(out.c_a, 0)
    np.testing.assert_allclose(out.ddxi_c, [0.05, 0, 0.2, 0, 0, 0])


def test_leader_clips_a_roll_that_the_line_ends_cannot_follow():
    vl = _leader(ReferenceCtrlSettings())
    zeta = np.array([0, 2, 0, 0, -2, 0.0])
    out = vl.step(0.01, np.zeros(6), np.zeros(6), np.array([0, 0, 0, np.pi / 2, 0, 0]), zeta)
    assert out.status == STATUS_SOLVED
    # a roll about x moves the line ends along z: z'' = +-2 alpha'' within [z_min, z_max] shrunk
    assert 0 < out.ddxi_c[3] < np.pi / 2
    z_top = out.ddxi_c[2] + 2 * out.ddxi_c[3]  # the upper end, (0, 2, 0) rolled about x
    assert z_top <= (21.4 / 1.5 - 9.8) * 0.7 + 1e-6
    assert z_top == pytest_approx((21.4 / 1.5 - 9.8) * 0.7, 1e-5)  # the constraint is active
