"""In-process engine: start-up state, discrete semantics, determinism."""

from __future__ import annotations

import numpy as np

from conftest import CONFIG
from uav_sim.config.variants import load_variant
from uav_sim.engine.inproc import initial_positions, run


def test_uavs_start_hovering_at_their_desired_positions():
    s, _ = load_variant(CONFIG / "paper.yaml", "ref_pd")
    traj = run(s)
    np.testing.assert_array_equal(traj.pos[0], initial_positions(s))
    np.testing.assert_array_equal(traj.pos[0], traj.r_d[0])
    np.testing.assert_array_equal(traj.state[0, :, 3:], 0)


def test_step_k_uses_neighbour_values_of_step_k_minus_1():
    """A change of the reference reaches UAV i exactly hops(VL -> i) steps later."""
    s, _ = load_variant(CONFIG / "paper.yaml", "no_ref", ["duration=0.1"])
    traj = run(s)
    hops_from_leader = s.graph.hops(0) + 1  # UAV 1 is linked to the VL
    for i in range(s.n):
        moved = np.flatnonzero(np.any(traj.xi[:, i] != traj.xi[0, i], axis=1))
        # xi_c changes at step 1; UAV 1 sees it at step 2, its neighbours at 3, ...
        assert moved[0] == hops_from_leader[i] + 1, (i, moved[:3])


def test_runs_are_deterministic():
    s, _ = load_variant(CONFIG / "paper.yaml", "ref_pd")
    a, b = run(s), run(s)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.c_a, b.c_a)


def test_trajectory_record_shapes():
    s, _ = load_variant(CONFIG / "paper.yaml", "ref_pd", ["duration=0.5"])
    traj = run(s)
    k1 = s.steps + 1
    assert traj.t.shape == (k1,) and traj.t[-1] == 0.5
    assert traj.state.shape == (k1, 6, 12) and traj.r_d.shape == (k1, 6, 3)
    assert traj.xi.shape == traj.zeta.shape == (k1, 6, 6)
    assert traj.xi_c.shape == traj.c_a.shape == (k1, 6) and traj.qp_status.shape == (k1,)
    np.testing.assert_allclose(traj.t, np.arange(k1) * s.dt, atol=1e-12)  # one record per step, from t = 0
    np.testing.assert_allclose(traj.r_d[0], initial_positions(s), atol=1e-12)  # they start where they should be
    assert np.isfinite(traj.state).all() and np.isfinite(traj.xi).all() and np.isfinite(traj.c_a).all()
