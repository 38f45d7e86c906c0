"""Is a scenario's discrete consensus stable, and which rate self-weight makes it so.

One step of the Ren law (uav_consensus.consensus.ren_step) is linear about consensus with
the leader at rest. Per axis, with P = D^-1 A (D = diag(eta_i), A the UAV links, eta_i
counting the leader link) and F the rate feed-forward,

    xi'(k) = F xi'(k-1) - kappa (I - P) xi(k-1),    xi(k) = xi(k-1) + dt xi'(k),

F = P for the paper's law, F = (s I + A) / (eta + s) with the own-rate weight s
(ren_step_self_weighted). The estimates converge exactly when the spectral radius of that
2n x 2n step matrix is below 1. The paper's F = P has eigenvalues near -1 on bipartite
graphs (paths, rings, grids): the one-step-old rates then flip sign every step and no
kappa is small enough. A small s moves those eigenvalues off -1 and costs almost nothing
in tracking; `auto_self_weight` picks the s with the smallest spectral radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from uav_consensus.graph import FormationGraph

#: auto keeps the paper's law (s = 0) where its slowest mode decays at least this fast
#: (1/s: an e-fold within a second), and stabilises it otherwise.
MIN_DECAY_PER_S = 1.0
#: the own-rate weights auto searches (a log grid, then a bounded refinement)
WEIGHT_RANGE = (1e-3, 10.0)


@dataclass(frozen=True)
class ConsensusStability:
    """What the load-time check found: the weight in use, its spectral radius, and why."""

    law: str
    weight: float  # own-rate weight in use (ren only)
    spectral_radius: float  # of the law in use, at its kappa and dt
    plain_spectral_radius: float  # of the paper's law (weight 0) on the same graph
    auto: bool  # the weight was chosen by `auto`

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def margin(self) -> float:
        """1 - spectral radius: the fraction a disturbance shrinks by each step."""
        return 1.0 - self.spectral_radius


def step_matrix(graph: FormationGraph, kappa: float, dt: float, weight: float | np.ndarray = 0.0,
                law: str = "ren") -> np.ndarray:
    """One step of the consensus law on [xi; xi'] (one axis), leader at rest; `weight` the
    own-rate weight, one for all or one per UAV. A UAV with no link left dead-reckons
    (its rate carried on, no pull), as ren_step does."""
    a = graph.adjacency
    n = a.shape[0]
    eye = np.eye(n)
    eta = graph.eta()
    cut = eta == 0.0
    safe_eta = np.where(cut, 1.0, eta)
    p = a / safe_eta[:, None]
    pull = kappa * (eye - p)
    pull[cut] = 0.0
    s = np.broadcast_to(np.asarray(weight, dtype=float), (n,))
    # first_order: xi'(k) = -kappa (I - P) xi(k-1), no rate feed-forward
    ff = np.zeros((n, n)) if law == "first_order" else (np.diag(s) + a) / np.where(cut, 1.0, eta + s)[:, None]
    ff[cut] = eye[cut]
    return np.block([[eye - dt * pull, dt * ff], [-pull, ff]])


def radius_after_drop(graph: FormationGraph, kappa: float, dt: float, weight: float, dropped: set[int],
                      leader_dropped: bool = False, own_lost: bool = True) -> float:
    """Spectral radius of the law the UAVs left fly once `dropped` (0-based UAVs; the virtual
    leader too with leader_dropped) fell silent and their neighbours left them out.

    own_lost: the weight a UAV lost goes to its own rate (UavGroup does this), else the paper's
    law on what is left. A group cut off from the leader has a common-rate mode at exactly 1:
    it agrees on a rate instead of tracking; above 1 it diverges."""
    keep = np.array([i for i in range(graph.n) if i not in dropped], dtype=np.int64)
    a = graph.adjacency[np.ix_(keep, keep)]
    b = np.zeros(keep.size) if leader_dropped else graph.leader_links[keep]
    lost = graph.eta()[keep] - a.sum(axis=1) - b
    own = weight + (lost if own_lost else 0.0)
    return float(np.abs(np.linalg.eigvals(step_matrix(FormationGraph(a, b), kappa, dt, own))).max())


def spectral_radius(graph: FormationGraph, kappa: float, dt: float, weight: float = 0.0,
                    law: str = "ren") -> float:
    """Largest |eigenvalue| of step_matrix: below 1 the estimates converge, above 1 they diverge."""
    return _radius_cached(graph.adjacency.tobytes(), graph.leader_links.tobytes(), graph.n,
                          float(kappa), float(dt), float(weight), law)


@lru_cache(maxsize=4096)
def _radius_cached(adj: bytes, links: bytes, n: int, kappa: float, dt: float, weight: float, law: str) -> float:
    g = FormationGraph(np.frombuffer(adj).reshape(n, n), np.frombuffer(links))
    return float(np.abs(np.linalg.eigvals(step_matrix(g, kappa, dt, weight, law))).max())


def auto_self_weight(graph: FormationGraph, kappa: float, dt: float) -> tuple[float, float]:
    """(weight, spectral radius) that `consensus.rate_self_weight: auto` uses.

    The paper's law (0) where it decays at least MIN_DECAY_PER_S; elsewhere the weight in
    WEIGHT_RANGE with the smallest spectral radius: a log grid of 41 weights, refined by a
    bounded scalar search between the best one's grid neighbours.
    """
    plain = spectral_radius(graph, kappa, dt, 0.0)
    if plain <= math.exp(-MIN_DECAY_PER_S * dt):
        return 0.0, plain
    from scipy.optimize import minimize_scalar  # half a second to import: not in every node's start

    grid = np.geomspace(*WEIGHT_RANGE, 41)
    radii = [spectral_radius(graph, kappa, dt, w) for w in grid]
    best = int(np.argmin(radii))
    lo, hi = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    found = minimize_scalar(lambda w: spectral_radius(graph, kappa, dt, w), bounds=(lo, hi),
                            method="bounded", options={"xatol": 1e-4})
    weight, radius = (float(found.x), float(found.fun)) if found.fun < radii[best] else (float(grid[best]), radii[best])
    if plain <= radius:  # stable but slow, and no weight does better: keep the paper's law
        return 0.0, plain
    return round(weight, 6), spectral_radius(graph, kappa, dt, round(weight, 6))


def assess(graph: FormationGraph, law: str, kappa: float, dt: float, weight: float | None) -> ConsensusStability:
    """The check a scenario gets when it is loaded; weight None means `auto`."""
    if law == "leader_follower":  # no consensus: nothing to diverge
        return ConsensusStability(law, 0.0, 0.0, 0.0, weight is None)
    plain = spectral_radius(graph, kappa, dt, 0.0, law)
    if law != "ren":
        return ConsensusStability(law, 0.0, plain, plain, weight is None)
    if weight is None:
        w, rho = auto_self_weight(graph, kappa, dt)
        return ConsensusStability(law, w, rho, plain, True)
    return ConsensusStability(law, float(weight), spectral_radius(graph, kappa, dt, weight), plain, False)
