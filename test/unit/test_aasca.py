"""AASCA and its peers: exact budgets, reproducible seeds, the paper's update by hand, bounds."""

from __future__ import annotations

import numpy as np
import pytest

from uav_consensus.aasca import AASCA, EPS, OPTIMIZERS, BoundsError, minimize, run

BOX = [(-5.0, 5.0), (-5.0, 5.0), (0.0, 10.0)]


def sphere(shift):
    return lambda X: ((np.atleast_2d(X) - shift) ** 2).sum(axis=1)


@pytest.mark.parametrize("name", list(OPTIMIZERS))
@pytest.mark.parametrize("budget,pop", [(100, 30), (101, 30), (30, 30), (257, 16)])
def test_budget_is_exact(name, budget, pop):
    calls = []

    def f(X):
        calls.append(len(X))
        return (X**2).sum(axis=1)

    res = run(OPTIMIZERS[name](BOX, budget=budget, pop_size=pop, seed=0), f)
    assert sum(calls) == budget == res.nfev
    assert calls[0] == pop  # the initial population counts
    assert [h[0] for h in res.history] == list(np.cumsum(calls))
    assert all(b <= a for (_, a), (_, b) in zip(res.history, res.history[1:], strict=False))  # best-so-far


@pytest.mark.parametrize("name", list(OPTIMIZERS))
def test_seeds_reproduce(name):
    a = run(OPTIMIZERS[name](BOX, budget=300, seed=42), sphere(np.array([1, 2, 3])))
    b = run(OPTIMIZERS[name](BOX, budget=300, seed=42), sphere(np.array([1, 2, 3])))
    c = run(OPTIMIZERS[name](BOX, budget=300, seed=43), sphere(np.array([1, 2, 3])))
    assert np.array_equal(a.x, b.x) and a.fun == b.fun
    assert not np.array_equal(a.x, c.x)


@pytest.mark.parametrize("name", list(OPTIMIZERS))
def test_results_are_feasible_on_a_shifted_sphere(name):
    shift = np.array([3.3, -4.1, 8.7])
    res = run(OPTIMIZERS[name](BOX, budget=3000, seed=1), sphere(shift))
    lo, hi = np.array(BOX).T
    assert np.all(res.x >= lo) and np.all(res.x <= hi)
    assert res.fun == pytest.approx(float(sphere(shift)(res.x)[0]))
    if name != "random":
        assert res.fun < 1.0  # well below what random search finds with this budget


def test_paper_update_matches_a_hand_computation():
    """One paper-variant step on a 2 x 2 case, random numbers drawn in the code's order."""
    opt = AASCA([(0.0, 4.0), (-2.0, 2.0)], budget=8, pop_size=2, seed=7, variant="paper")
    X0 = opt.ask()
    opt.tell(X0, np.array([2.0, 1.0]))  # member 1 is Best
    X, best = opt.X.copy(), opt.best_x.copy()
    rng = np.random.default_rng(7)
    rng.random((2, 2))  # the initial population's draw
    t = 2 / 8
    moa = 0.2 + 0.8 * np.cos(np.pi * t / 2)
    mop = 1 - t ** (1 / 5)
    r1p = 2 - 2 * t
    r1, r2 = rng.random((2, 2)), rng.random((2, 2))
    z = np.array([4.0, 4.0]) * 0.5 + np.array([0.0, -2.0])  # (UB - LB) mu + LB
    glob = np.where(r2 > 0.5, best * mop * z, best / (mop + EPS) * z)
    s2, r3, r4 = rng.uniform(0, 2 * np.pi, (2, 2)), rng.uniform(0, 2, (2, 2)), rng.random((2, 2))
    local = X + mop * r1p * np.where(r4 <= 0.5, np.sin(s2), np.cos(s2)) * np.abs(r3 * best - X)
    expected = np.clip(np.where(r1 < moa, glob, local), [0.0, -2.0], [4.0, 2.0])
    np.testing.assert_array_equal(opt.ask(), expected)
    assert opt.schedules() == pytest.approx((moa, mop, r1p))


def test_paper_variant_is_centre_biased_and_robust_is_not():
    """The paper's global step multiplies by the box centre: it finds an optimum at the centre
    at once and misses a shifted one; the robust variant does equally well on both."""
    box = [(-100.0, 100.0)] * 5
    shift = np.array([37.0, -52.0, 11.0, 80.0, -23.0])
    out = {}
    for variant in ("paper", "robust"):
        centred = minimize(sphere(np.zeros(5)), box, budget=20000, seed=3, variant=variant).fun
        shifted = minimize(sphere(shift), box, budget=20000, seed=3, variant=variant).fun
        out[variant] = (centred, shifted)
    assert out["paper"][0] < 1e-12 and out["paper"][1] > 1.0
    assert out["robust"][0] < 1e-6 and out["robust"][1] < 1e-6


def test_robust_switches_are_independent():
    o = AASCA(BOX, budget=60, variant="robust", greedy=False, local_step="absolute")
    assert (o.global_step, o.local_step, o.greedy) == ("difference", "absolute", False)
    p = AASCA(BOX, budget=60, variant="paper", global_step="difference")
    assert (p.global_step, p.local_step, p.greedy) == ("difference", "absolute", False)


@pytest.mark.parametrize("bounds,budget,pop,match", [
    ([(1.0, 1.0)], 100, 10, "lower 1.0 must be below upper 1.0"),
    ([(2.0, 1.0)], 100, 10, "must be below"),
    ([(0.0, float("nan"))], 100, 10, "finite"),
    ([(0.0, 1.0)], 5, 10, "at least the population size"),
    ([0.0, 1.0], 100, 10, "pairs"),
])
def test_bad_bounds_and_budgets_raise(bounds, budget, pop, match):
    with pytest.raises(BoundsError, match=match):
        AASCA(bounds, budget=budget, pop_size=pop)


def test_non_vectorized_and_callback():
    seen = []
    res = minimize(lambda x: float(np.sum(x**2)), BOX, budget=90, vectorized=False, seed=0,
                   callback=lambda o: seen.append(o.nfev))
    assert seen == [30, 60, 90] and res.nfev == 90
