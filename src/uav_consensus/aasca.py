"""Adaptive arithmetic sine cosine optimiser (AASCA, paper section 4), and its peers.

Pure numpy. Every optimiser here has the same interface:

    res = minimize(fun, bounds, budget=10_000, pop_size=30, seed=1, variant="paper")
    res.x, res.fun, res.nfev, res.history   # history: best-so-far after each evaluation batch

or, ask/tell:

    opt = AASCA(bounds, budget=..., seed=...)
    while not opt.done:
        X = opt.ask()              # (m, dim), m <= pop_size; the last batch fits the budget exactly
        opt.tell(X, fun(X))

Budgets count evaluations exactly (the initial population included), and every schedule
(MOA, MOP, the sine-cosine amplitude) runs on the fraction of the budget used, t/T =
nfev/budget, so a run of any budget sweeps the whole schedule.

Variants of AASCA:
  "paper"   eqs. (45)-(49) as written: global step with probability MOA (r1 < MOA),
            multiplication/division around the box point z = LB + mu (UB - LB) (mu = 0.5,
            i.e. the centre); local step x + MOP r1' sin|cos(r2) |r3 Best - x|; the
            population is replaced by the new one (the best-so-far is kept).
  "robust"  the same structure without the pull towards the centre of the box (Kudela
            2022): three changes, each behind a switch for ablation:
              global_step="difference": the multiplication branch becomes
                  Best + (1 + MOP)/2 (x_a - x_b) (a scaled difference of two random members)
                  and the division branch a uniform step of width (UB - LB) MOP^2 around
                  Best, instead of Best x MOP x z and Best / MOP x z around the box point z.
                  Relative steps alone lose any dimension the population agrees on; the
                  box-width step keeps it searchable and is still independent of the shift;
              local_step="relative": r3 (Best - x) instead of |r3 Best - x|: the step is
                  towards Best (swinging past it with the sine/cosine) and does not
                  depend on where the origin is;
              greedy=True: a member is replaced only by a better candidate.
Peers: AOA (Abualigah et al. 2021), SCA (Mirjalili 2016), random search.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

EPS = 2.220446049250313e-16
VARIANTS = ("paper", "robust")


class BoundsError(ValueError):
    """Unusable bounds or budget (lower >= upper, non-finite, budget below the population)."""


def check_bounds(bounds: ArrayLike, budget: int, pop_size: int) -> tuple[np.ndarray, np.ndarray]:
    b = np.asarray(bounds, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise BoundsError(f"bounds must be a list of (lower, upper) pairs, got shape {b.shape}")
    if not np.isfinite(b).all():
        raise BoundsError("bounds must be finite numbers")
    lo, hi = b[:, 0], b[:, 1]
    if np.any(lo >= hi):
        j = int(np.flatnonzero(lo >= hi)[0])
        raise BoundsError(f"bounds[{j}]: lower {lo[j]} must be below upper {hi[j]}")
    if pop_size < 2:
        raise BoundsError(f"pop_size must be >= 2, got {pop_size}")
    if budget < pop_size:
        raise BoundsError(f"budget ({budget}) must be at least the population size ({pop_size})")
    return lo, hi


@dataclass
class OptimizeResult:
    x: np.ndarray
    fun: float
    nfev: int
    history: list[tuple[int, float]] = field(default_factory=list)  # (nfev, best-so-far)
    method: str = ""


class PopulationOptimizer:
    """Budget accounting, best-so-far, ask/tell; subclasses implement _propose()."""

    name = "base"

    def __init__(self, bounds: ArrayLike, *, budget: int, pop_size: int = 30, seed: int | None = None):
        self.lo, self.hi = check_bounds(bounds, budget, pop_size)
        self.dim = self.lo.size
        self.budget, self.pop_size = int(budget), int(pop_size)
        self.rng = np.random.default_rng(seed)
        self.nfev = 0
        self.X: np.ndarray | None = None  # current population
        self.F: np.ndarray | None = None
        self.best_x = None
        self.best_f = np.inf
        self.history: list[tuple[int, float]] = []
        self._pending: np.ndarray | None = None

    @property
    def done(self) -> bool:
        return self.nfev >= self.budget

    @property
    def progress(self) -> float:
        """t / T: fraction of the budget used (drives every schedule)."""
        return self.nfev / self.budget

    def ask(self) -> np.ndarray:
        if self.done:
            raise RuntimeError("budget exhausted")
        if self.X is None:
            cand = self.lo + self.rng.random((self.pop_size, self.dim)) * (self.hi - self.lo)
        else:
            cand = np.clip(self._propose(), self.lo, self.hi)
        m = min(cand.shape[0], self.budget - self.nfev)
        self._pending = cand[:m]
        return self._pending.copy()

    def tell(self, X: np.ndarray, f: np.ndarray) -> None:
        f = np.asarray(f, dtype=float).reshape(-1)
        if self._pending is None or X.shape != self._pending.shape or f.size != X.shape[0]:
            raise ValueError("tell() needs the batch ask() returned and one value per row")
        f = np.where(np.isfinite(f), f, np.inf)  # a failed evaluation is the worst value
        self.nfev += f.size
        i = int(np.argmin(f))
        if f[i] < self.best_f:
            self.best_f, self.best_x = float(f[i]), X[i].copy()
        self.history.append((self.nfev, self.best_f))
        self._accept(X, f)
        self._pending = None

    def _accept(self, X: np.ndarray, f: np.ndarray) -> None:
        """Default: the new batch replaces the members it covers."""
        if self.X is None:
            self.X, self.F = X.copy(), f.copy()
        else:
            self.X[: len(f)], self.F[: len(f)] = X, f

    def _greedy_accept(self, X: np.ndarray, f: np.ndarray) -> None:
        if self.X is None:
            self.X, self.F = X.copy(), f.copy()
            return
        better = f < self.F[: len(f)]
        self.X[: len(f)][better], self.F[: len(f)][better] = X[better], f[better]

    def _propose(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def result(self) -> OptimizeResult:
        return OptimizeResult(self.best_x, self.best_f, self.nfev, list(self.history), self.name)


class AASCA(PopulationOptimizer):
    """Adaptive arithmetic sine cosine optimiser (see the module docstring)."""

    name = "aasca"

    def __init__(self, bounds: ArrayLike, *, budget: int, pop_size: int = 30, seed: int | None = None,
                 variant: str = "paper", global_step: str | None = None, local_step: str | None = None,
                 greedy: bool | None = None, moa_min: float = 0.2, moa_max: float = 1.0,
                 alpha: float = 5.0, mu: float = 0.5, a: float = 2.0):
        super().__init__(bounds, budget=budget, pop_size=pop_size, seed=seed)
        if variant not in VARIANTS:
            raise BoundsError(f"unknown AASCA variant {variant!r} (expected one of {VARIANTS})")
        robust = variant == "robust"
        self.global_step = global_step or ("difference" if robust else "box")
        self.local_step = local_step or ("relative" if robust else "absolute")
        self.greedy = robust if greedy is None else greedy
        if self.global_step not in ("box", "difference") or self.local_step not in ("absolute", "relative"):
            raise BoundsError("global_step must be box|difference and local_step absolute|relative")
        self.variant = variant
        self.name = f"aasca-{variant}"
        self.moa_min, self.moa_max, self.alpha, self.mu, self.a = moa_min, moa_max, alpha, mu, a

    def schedules(self) -> tuple[float, float, float]:
        """(MOA, MOP, r1') at the current fraction of the budget (paper eqs. 45, 48, 49)."""
        t = self.progress
        moa = self.moa_min + (self.moa_max - self.moa_min) * np.cos(np.pi * t / 2.0)
        mop = 1.0 - t ** (1.0 / self.alpha)
        return moa, mop, self.a - self.a * t

    def _propose(self) -> np.ndarray:
        X, best = self.X, self.best_x
        n, d = X.shape
        rng = self.rng
        moa, mop, r1p = self.schedules()
        r1, r2 = rng.random((n, d)), rng.random((n, d))
        if self.global_step == "box":
            z = (self.hi - self.lo) * self.mu + self.lo  # eq. (47): the centre for mu = 0.5
            mult = best * mop * z
            div = best / (mop + EPS) * z
        else:  # around Best, from differences and the box width only: shift-invariant
            i, j = rng.integers(n, size=(2, n))
            mult = best + (0.5 + 0.5 * mop) * (X[i] - X[j])
            div = best + mop * mop * (self.hi - self.lo) * (rng.random((n, d)) - 0.5)
        glob = np.where(r2 > 0.5, mult, div)  # eq. (46)
        s2 = rng.uniform(0.0, 2.0 * np.pi, (n, d))
        r3 = rng.uniform(0.0, 2.0, (n, d))
        r4 = rng.random((n, d))
        # absolute (eq. 49): |r3 Best - x| scales with where Best is; relative: r3 (Best - x)
        gap = np.abs(r3 * best - X) if self.local_step == "absolute" else r3 * (best - X)
        local = X + mop * r1p * np.where(r4 <= 0.5, np.sin(s2), np.cos(s2)) * gap  # eq. (49)
        return np.where(r1 < moa, glob, local)  # r1 < MOA: global search, as the paper writes

    def _accept(self, X: np.ndarray, f: np.ndarray) -> None:
        (self._greedy_accept if self.greedy else super()._accept)(X, f)


class AOA(PopulationOptimizer):
    """Arithmetic optimisation algorithm (Abualigah et al., CMAME 376, 2021), as published:
    MOA(t) = Min + t (Max - Min)/T; exploration (division/multiplication) when r1 > MOA,
    exploitation (subtraction/addition) otherwise, both around Best with the box point
    (UB - LB) mu + LB, mu = 0.499, alpha = 5; a member keeps its place unless improved."""

    name = "aoa"

    def __init__(self, bounds: ArrayLike, *, budget: int, pop_size: int = 30, seed: int | None = None,
                 moa_min: float = 0.2, moa_max: float = 1.0, alpha: float = 5.0, mu: float = 0.499):
        super().__init__(bounds, budget=budget, pop_size=pop_size, seed=seed)
        self.moa_min, self.moa_max, self.alpha, self.mu = moa_min, moa_max, alpha, mu

    def _propose(self) -> np.ndarray:
        X, best = self.X, self.best_x
        n, d = X.shape
        t = self.progress
        moa = self.moa_min + t * (self.moa_max - self.moa_min)
        mop = 1.0 - t ** (1.0 / self.alpha)
        z = (self.hi - self.lo) * self.mu + self.lo
        r1, r2, r3 = (self.rng.random((n, d)) for _ in range(3))
        explore = np.where(r2 > 0.5, best / (mop + EPS) * z, best * mop * z)
        exploit = np.where(r3 > 0.5, best - mop * z, best + mop * z)
        return np.where(r1 > moa, explore, exploit)

    def _accept(self, X: np.ndarray, f: np.ndarray) -> None:
        self._greedy_accept(X, f)


class SCA(PopulationOptimizer):
    """Sine cosine algorithm (Mirjalili, Knowledge-Based Systems 96, 2016), as published:
    x <- x + r1 sin|cos(r2) |r3 P - x|, r1 = a - t a/T (a = 2), P the best so far."""

    name = "sca"

    def __init__(self, bounds: ArrayLike, *, budget: int, pop_size: int = 30, seed: int | None = None, a: float = 2.0):
        super().__init__(bounds, budget=budget, pop_size=pop_size, seed=seed)
        self.a = a

    def _propose(self) -> np.ndarray:
        X, best = self.X, self.best_x
        n, d = X.shape
        r1 = self.a - self.a * self.progress
        r2 = self.rng.uniform(0.0, 2.0 * np.pi, (n, d))
        r3 = self.rng.uniform(0.0, 2.0, (n, d))
        r4 = self.rng.random((n, d))
        return X + r1 * np.where(r4 < 0.5, np.sin(r2), np.cos(r2)) * np.abs(r3 * best - X)


class RandomSearch(PopulationOptimizer):
    """Uniform sampling of the box (the floor every optimiser must beat)."""

    name = "random"

    def _propose(self) -> np.ndarray:
        return self.lo + self.rng.random((self.pop_size, self.dim)) * (self.hi - self.lo)


OPTIMIZERS: dict[str, Callable[..., PopulationOptimizer]] = {
    "aasca-paper": lambda b, **k: AASCA(b, variant="paper", **k),
    "aasca-robust": lambda b, **k: AASCA(b, variant="robust", **k),
    "aoa": AOA,
    "sca": SCA,
    "random": RandomSearch,
}


def run(opt: PopulationOptimizer, fun: Callable, vectorized: bool = True,
        callback: Callable[[PopulationOptimizer], None] | None = None) -> OptimizeResult:
    """Drive an ask/tell optimiser to the end of its budget."""
    while not opt.done:
        X = opt.ask()
        f = fun(X) if vectorized else np.array([fun(x) for x in X])
        opt.tell(X, f)
        if callback is not None:
            callback(opt)
    return opt.result()


def minimize(fun: Callable, bounds: ArrayLike, *, budget: int, pop_size: int = 30, seed: int | None = None,
             variant: str = "paper", vectorized: bool = True, callback: Callable[..., Any] | None = None,
             **switches: Any) -> OptimizeResult:
    """Minimise fun over the box with AASCA. fun takes a (pop, dim) array when vectorized."""
    opt = AASCA(bounds, budget=budget, pop_size=pop_size, seed=seed, variant=variant, **switches)
    return run(opt, fun, vectorized, callback)
