"""Graph utilities, Ren consensus, first-order consensus and max-distance consensus."""

from __future__ import annotations

import numpy as np
import pytest

from uav_consensus.consensus import exact_ren_rates, pinned_step, ren_step
from uav_consensus.graph import FormationGraph, GraphError
from uav_consensus.maxdist import global_zeta, initial_zeta, maxdist_step

PAPER_EDGES = [(0, 1), (0, 2), (0, 5), (5, 3), (3, 4)]


def paper_graph() -> FormationGraph:
    return FormationGraph.from_edges(6, PAPER_EDGES, [0])


def test_graph_matrices_of_the_paper_graph():
    g = paper_graph()
    lap = g.laplacian()
    np.testing.assert_array_equal(lap.sum(axis=1), 0)
    np.testing.assert_array_equal(np.diag(lap), [3, 1, 1, 2, 1, 2])
    assert g.diameter() == 4  # 2-1-6-4-5
    np.testing.assert_array_equal(g.eta(), [4, 1, 1, 2, 1, 2])
    ext = g.extended_adjacency()
    assert ext.shape == (7, 7) and ext[0, 6] == ext[6, 0] == 1 and ext[1:6, 6].sum() == 0
    assert g.unreachable_from_leader() == []
    assert sorted(g.edges()) == sorted(tuple(sorted(e)) for e in PAPER_EDGES)


def test_graph_rejects_bad_wiring():
    with pytest.raises(GraphError, match="self-loop"):
        FormationGraph.from_edges(3, [(0, 0)], [0])
    with pytest.raises(GraphError, match="out of range"):
        FormationGraph.from_edges(3, [(0, 3)], [0])
    with pytest.raises(GraphError, match=r"UAV\(s\) 3 have no path"):
        FormationGraph.from_edges(3, [(0, 1)], [0])


@pytest.mark.parametrize("edges,leader", [(PAPER_EDGES, [0]), ([(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)], [5]),
                                          ([(0, 1), (2, 3), (4, 5), (1, 2)], [0, 4])])
def test_ren_with_exact_rates_converges_at_rate_kappa(edges, leader):
    g = FormationGraph.from_edges(6, edges, leader)
    kappa, dt = 2.0, 1e-3
    rng = np.random.default_rng(3)
    xi = rng.normal(size=(6, 6))

    def leader_state(t):
        return np.array([np.sin(t), t, 0.5 * t**2, 0.1 * t, np.cos(t), 0.0]), \
            np.array([np.cos(t), 1.0, t, 0.1, -np.sin(t), 0.0])

    xc, _ = leader_state(0.0)
    e0 = np.abs(xi - xc).max()
    t = 0.0
    for _ in range(1000):  # RK2 (midpoint) on the exact continuous law
        xc, dxc = leader_state(t)
        k1 = exact_ren_rates(xi, xc, dxc, g.adjacency, g.leader_links, kappa)
        xc2, dxc2 = leader_state(t + dt / 2)
        k2 = exact_ren_rates(xi + dt / 2 * k1, xc2, dxc2, g.adjacency, g.leader_links, kappa)
        xi = xi + dt * k2
        t += dt
    xc, _ = leader_state(t)
    # every UAV's error decays as exp(-kappa t), whatever the graph
    np.testing.assert_allclose(np.abs(xi - xc).max() / e0, np.exp(-kappa * t), rtol=1e-3)


def test_discrete_ren_step_tracks_a_moving_reference():
    g = paper_graph()
    csr = g.consensus_csr()
    n, kappa, dt = 6, 5.0, 0.01
    world, dworld = np.zeros((n + 1, 6)), np.zeros((n + 1, 6))
    new, dnew = np.zeros((n, 6)), np.zeros((n, 6))
    rows = np.arange(n, dtype=np.int64)
    rate = np.array([1.0, 0.0, 3.0, 0.2, 0.0, 0.0])
    for k in range(1, 1001):
        ren_step(world, dworld, np.zeros_like(world), rows, csr.ptr, csr.idx, csr.w, kappa, dt, new, dnew,
                 np.zeros_like(new))
        world[:n], dworld[:n] = new, dnew
        world[n], dworld[n] = rate * k * dt, rate
    # one-step-old rates make it lag a little, but it tracks and the rates agree
    assert np.abs(world[:n] - world[n]).max() < 0.01
    np.testing.assert_allclose(dworld[:n], np.tile(rate, (n, 1)), atol=1e-6)


def test_first_order_consensus_lags_a_ramp_and_ren_does_not():
    g = paper_graph()
    csr = g.consensus_csr()
    n, kappa, dt = 6, 5.0, 0.01
    rows = np.arange(n, dtype=np.int64)
    out = {}
    for law in ("ren", "first_order"):
        world, dworld = np.zeros((n + 1, 6)), np.zeros((n + 1, 6))
        new, dnew = np.zeros((n, 6)), np.zeros((n, 6))
        for k in range(1, 1001):
            acc = np.zeros_like(new)
            if law == "ren":
                ren_step(world, dworld, np.zeros_like(world), rows, csr.ptr, csr.idx, csr.w, kappa, dt, new, dnew, acc)
            else:
                pinned_step(world, dworld, rows, csr.ptr, csr.idx, csr.w, kappa, dt, new, dnew, acc)
            world[:n], dworld[:n] = new, dnew
            world[n, 0], dworld[n, 0] = k * dt, 1.0
        out[law] = world[n, 0] - world[:n, 0]
    assert out["first_order"].min() > 0.15  # steady lag of a first-order law on a ramp
    assert np.abs(out["ren"]).max() < 0.01


@pytest.mark.parametrize("edges,leader", [
    (PAPER_EDGES, [0]),
    ([(i, i + 1) for i in range(7)], [0]),  # path graph: the bound is tight
    ([(0, 1), (1, 2), (2, 3), (3, 0), (0, 4)], [2]),
])
def test_max_distance_reaches_global_zeta_in_diameter_steps(edges, leader):
    n = max(max(e) for e in edges) + 1
    g = FormationGraph.from_edges(n, edges, leader)
    rng = np.random.default_rng(4)
    r_rel = rng.normal(size=(n, 3))
    target = global_zeta(r_rel)
    csr = g.uav_csr()
    rows = np.arange(n, dtype=np.int64)
    zeta = initial_zeta(r_rel)
    history = [zeta.copy()]
    for _ in range(g.diameter()):
        new = np.empty_like(zeta)
        maxdist_step(zeta, rows, csr.ptr, csr.idx, new)
        zeta = new
        history.append(zeta.copy())
    np.testing.assert_array_equal(zeta, np.tile(target, (n, 1)))
    if edges[0] == (0, 1) and len(edges) == n - 1 and all(e == (i, i + 1) for i, e in enumerate(edges)):
        # path with extremes placed at the two ends needs every one of the diameter steps
        r_rel = np.zeros((n, 3))
        r_rel[:, 0] = np.arange(n)
        zeta = initial_zeta(r_rel)
        for _ in range(g.diameter() - 1):
            new = np.empty_like(zeta)
            maxdist_step(zeta, rows, csr.ptr, csr.idx, new)
            zeta = new
        assert not np.array_equal(zeta, np.tile(global_zeta(r_rel), (n, 1)))


def test_ren_acceleration_is_the_derivative_of_the_law():
    """The fed-forward xi_i'' tracks a reference's acceleration (here a parabola in x)."""
    g = paper_graph()
    csr = g.consensus_csr()
    n, kappa, dt = 6, 5.0, 0.001
    rows = np.arange(n, dtype=np.int64)
    world, dworld, ddworld = (np.zeros((n + 1, 6)) for _ in range(3))
    new, dnew, ddnew = (np.zeros((n, 6)) for _ in range(3))
    for k in range(1, 4001):
        ren_step(world, dworld, ddworld, rows, csr.ptr, csr.idx, csr.w, kappa, dt, new, dnew, ddnew)
        world[:n], dworld[:n], ddworld[:n] = new, dnew, ddnew
        t = k * dt
        world[n, 0], dworld[n, 0], ddworld[n, 0] = 0.25 * t * t, 0.5 * t, 0.5
    # values of step k-1 lag the true acceleration by kappa dt a / 2 at most
    np.testing.assert_allclose(ddworld[:n, 0], 0.5, atol=kappa * dt * 0.5 / 2 + 1e-9)
    np.testing.assert_allclose(ddworld[:n, 1:], 0.0, atol=1e-12)


def test_a_dropped_neighbour_leaves_the_sums_and_an_isolated_uav_holds():
    """UavGroup.drop: weights of the dropped rows go to 0 (eta renormalised) and the rate they
    fed forward becomes the UAV's own (own-rate weight = the weight lost); restored, the plain law
    again; with no input left the estimate dead-reckons along its last rate for HOLD_HORIZON_S,
    then holds."""
    from conftest import CONFIG
    from uav_consensus.graph import Csr
    from uav_sim.config.scenario import load_scenario
    from uav_sim.core.agents import HOLD_HORIZON_S, UavGroup

    p = load_scenario(CONFIG / "paper.yaml").vehicle.packed()
    no_maxdist = Csr(np.array([0, 0]), np.array([], dtype=np.int64), np.array([]))

    def group(idx, w):
        csr = Csr(np.array([0, len(idx)]), np.array(idx, dtype=np.int64), np.array(w, dtype=float))
        return UavGroup(np.array([0]), np.zeros((1, 3)), np.zeros(6), "ren", 5.0, 0.01, 1, p, csr, no_maxdist)

    rng = np.random.default_rng(3)
    w_xi, w_dxi, w_ddxi = (rng.normal(size=(3, 6)) for _ in range(3))
    zeta = np.zeros((3, 6))
    full, reduced = group([1, 2], [1.0, 2.0]), group([2], [2.0])
    full.drop({1})
    np.testing.assert_array_equal(full.own_weights, [1.0])
    full.step(w_xi.copy(), w_dxi.copy(), w_ddxi.copy(), zeta, None)
    reduced.step(w_xi.copy(), w_dxi.copy(), w_ddxi.copy(), zeta, None)
    want_rate = (1.0 * w_dxi[0] + 2.0 * w_dxi[2]) / 3.0 - 5.0 * (w_xi[0] - w_xi[2])
    np.testing.assert_allclose(full.dxi[0], want_rate, rtol=1e-12)  # its own rate where uav 1's was
    np.testing.assert_allclose(full.xi[0], w_xi[0] + 0.01 * want_rate, rtol=1e-12)
    assert not np.allclose(full.dxi, reduced.dxi)  # not the plain law on what is left
    full.restore({1})
    np.testing.assert_array_equal(full.own_weights, [0.0])

    alone = group([1], [1.0])
    alone.drop({1})
    xi, dxi = w_xi.copy(), w_dxi.copy()
    alone.step(xi, dxi, w_ddxi, zeta, None)
    np.testing.assert_allclose(alone.xi[0], w_xi[0] + 0.01 * w_dxi[0])  # along its own last rate
    np.testing.assert_array_equal(alone.dxi[0], w_dxi[0])
    for _ in range(int(HOLD_HORIZON_S / 0.01) + 5):
        xi[0], dxi[0] = alone.xi[0], alone.dxi[0]
        alone.step(xi, dxi, w_ddxi, zeta, None)
    np.testing.assert_array_equal(alone.dxi[0], 0.0)  # past the horizon: the estimate is held
    held = alone.xi[0].copy()
    xi[0], dxi[0] = alone.xi[0], alone.dxi[0]
    alone.step(xi, dxi, w_ddxi, zeta, None)
    np.testing.assert_array_equal(alone.xi[0], held)


def test_a_rejoining_uav_takes_its_state_from_its_neighbours():
    """UavGroup.rejoin: the weighted mean of the neighbours' estimates one step along their
    rates (a dropped neighbour left out), their mean rate, and the max/min of zeta with its
    own r_rel; with no neighbour left it refuses."""
    from conftest import CONFIG
    from uav_consensus.graph import Csr
    from uav_sim.config.scenario import load_scenario
    from uav_sim.core.agents import UavGroup

    p = load_scenario(CONFIG / "paper.yaml").vehicle.packed()
    csr = Csr(np.array([0, 3]), np.array([1, 2, 3], dtype=np.int64), np.array([1.0, 3.0, 1.0]))
    md = Csr(np.array([0, 2]), np.array([1, 2], dtype=np.int64), np.array([1.0, 1.0]))
    r_rel = np.array([[0.5, -4.0, 0.0]])
    g = UavGroup(np.array([0]), r_rel, np.zeros(6), "ren", 5.0, 0.01, 1, p, csr, md)
    rng = np.random.default_rng(7)
    w_xi, w_dxi, w_ddxi = (rng.normal(size=(4, 6)) for _ in range(3))
    w_zeta = rng.normal(size=(4, 6))
    g.drop({3})
    veh = rng.normal(size=12)
    g.rejoin(w_xi, w_dxi, w_ddxi, w_zeta, veh)
    want = (1.0 * (w_xi[1] + 0.01 * w_dxi[1]) + 3.0 * (w_xi[2] + 0.01 * w_dxi[2])) / 4.0
    np.testing.assert_allclose(g.xi[0], want, rtol=1e-12)
    np.testing.assert_allclose(g.dxi[0], (w_dxi[1] + 3.0 * w_dxi[2]) / 4.0, rtol=1e-12)
    own = np.concatenate([r_rel[0], r_rel[0]])
    np.testing.assert_array_equal(g.zeta[0, :3], np.maximum.reduce([own[:3], w_zeta[1, :3], w_zeta[2, :3]]))
    np.testing.assert_array_equal(g.zeta[0, 3:], np.minimum.reduce([own[3:], w_zeta[1, 3:], w_zeta[2, 3:]]))
    np.testing.assert_array_equal(g.veh[0], veh)
    g.drop({1, 2})
    with pytest.raises(ValueError, match="none of them"):
        g.rejoin(w_xi, w_dxi, w_ddxi, w_zeta, veh)


def test_the_spectral_radius_of_the_discrete_law_predicts_the_engine():
    """Paper graph: kappa 5 below 1 (the engine flies), kappa 8 above (the engine's J is 706,
    benchmarks/results/delay_margin.md); a 24-UAV path is above 1 even at kappa 0.5."""
    g = paper_graph()
    assert g.ren_spectral_radius(5.0, 0.01) < 1.0 < g.ren_spectral_radius(8.0, 0.01)
    path = FormationGraph.from_edges(24, [(i, i + 1) for i in range(23)], [0])
    assert path.ren_spectral_radius(0.5, 0.01) > 1.0


def test_the_own_rate_weight_keeps_consensus_and_stabilises_a_long_path():
    """ren_step_self_weighted: at consensus with equal rates it moves everyone along that
    rate, as ren_step does; on a 24-UAV path its spectral radius is below 1 where the
    plain law's is above."""
    from uav_consensus.consensus import ren_step_self_weighted

    g = paper_graph()
    c = g.consensus_csr()
    n = g.n
    rate = np.array([0.5, -0.2, 1.0, 0.1, 0.0, -0.3])
    xi = np.tile(np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]), (n + 1, 1))
    dxi = np.tile(rate, (n + 1, 1))
    ddxi = np.zeros((n + 1, 6))
    outs = [np.zeros((n, 6)) for _ in range(3)]
    ren_step_self_weighted(xi, dxi, ddxi, np.arange(n), c.ptr, c.idx, c.w, 5.0, 0.01, 1.0, *outs)
    np.testing.assert_allclose(outs[1], dxi[:n], atol=1e-12)
    np.testing.assert_allclose(outs[0], xi[:n] + 0.01 * dxi[:n], atol=1e-12)
    path = FormationGraph.from_edges(24, [(i, i + 1) for i in range(23)], [0])
    assert path.ren_spectral_radius(5.0, 0.01, 1.0) < 1.0 < path.ren_spectral_radius(5.0, 0.01)
