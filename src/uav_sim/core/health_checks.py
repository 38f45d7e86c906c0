"""The health checks as numba kernels over arrays with any leading (time) axes (uav_sim.core.health).

Small numba kernels, so a node's check of one step costs microseconds, not a string of numpy
calls; the wrappers give them any leading axes. NaN propagates into a value (and so never passes
a bound: the non-finite check reports it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit


@njit(cache=True)
def _error_at(pos, r_d) -> float:
    """max_i |r_i - r_i^d| of one step; NaN as soon as one is NaN."""
    best = 0.0
    for i in range(pos.shape[0]):
        d0, d1, d2 = pos[i, 0] - r_d[i, 0], pos[i, 1] - r_d[i, 1], pos[i, 2] - r_d[i, 2]
        v = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if v > best or v != v:
            best = v
            if v != v:
                break
    return best


@njit(cache=True)
def _spread_at(xi, radius) -> float:
    """max over pairs of |p_i - p_j| + radius |a_i - a_j| of one step."""
    best = 0.0
    m = xi.shape[0]
    for i in range(m):
        for j in range(i + 1, m):
            p = 0.0
            a = 0.0
            for c in range(3):
                dp = xi[i, c] - xi[j, c]
                da = xi[i, c + 3] - xi[j, c + 3]
                p += dp * dp
                a += da * da
            v = math.sqrt(p) + radius * math.sqrt(a)
            if v > best or v != v:
                best = v
    return best


@njit(cache=True)
def _closest_at(pos) -> tuple[float, int, int]:
    """(distance, i, j) of the two UAVs closest to each other in one step (inf, -1, -1 for
    fewer than two); a pair with a NaN position is no pair (the non-finite check reports it)."""
    best, bi, bj = math.inf, -1, -1
    for i in range(pos.shape[0]):
        for j in range(i + 1, pos.shape[0]):
            d0, d1, d2 = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], pos[i, 2] - pos[j, 2]
            v = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if v < best:
                best, bi, bj = v, i, j
    return best, bi, bj


@njit(cache=True)
def _finite_at(a) -> bool:
    for v in a.flat:  # noqa: SIM110  (numba compiles no generator into all())
        if not math.isfinite(v):
            return False
    return True


@njit(cache=True)
def _error_kernel(pos, r_d, out) -> None:
    for t in range(pos.shape[0]):
        out[t] = _error_at(pos[t], r_d[t])


@njit(cache=True)
def _spread_kernel(xi, radius, out) -> None:
    for t in range(xi.shape[0]):
        out[t] = _spread_at(xi[t], radius)


@njit(cache=True)
def _closest_kernel(pos, out, out_i, out_j) -> None:
    for t in range(pos.shape[0]):
        out[t], out_i[t], out_j[t] = _closest_at(pos[t])


@njit(cache=True)
def _nonfinite_kernel(a, out) -> None:
    for t in range(a.shape[0]):
        out[t] = not _finite_at(a[t])


@njit(cache=True)
def one_uav_step(state, r_d, xi, spread_xi, radius) -> tuple[bool, float, float]:
    """(all finite, formation error, spread) of one node's step: the checks above, at once."""
    finite = _finite_at(state) and _finite_at(r_d) and _finite_at(xi)
    return finite, _error_at(state, r_d), _spread_at(spread_xi, radius)


def _stacked(a: np.ndarray, value_shape: tuple[int, ...]) -> tuple[np.ndarray, tuple[int, ...]]:
    """a (..., *value_shape) as a C-contiguous (T, *value_shape) float array, and the leading shape."""
    a = np.asarray(a, dtype=float)
    lead = a.shape[:a.ndim - len(value_shape)]
    return np.ascontiguousarray(a).reshape(math.prod(lead), *value_shape), lead


def formation_error(pos: np.ndarray, r_d: np.ndarray) -> np.ndarray | float:
    """max_i |r_i - r_i^d| over the UAV axis: (..., n, 3) -> (...). pos may be states
    (..., n, 12): their first three columns are the position."""
    shape = np.shape(pos)
    p, lead = _stacked(pos, shape[-2:])
    d, _ = _stacked(r_d, (shape[-2], 3))
    out = np.empty(p.shape[0])
    _error_kernel(p, d, out)
    return out.reshape(lead) if lead else out[0]


def estimate_spread(xi: np.ndarray, radius: float) -> np.ndarray | float:
    """max over pairs i < j of |p_i - p_j| + radius |a_i - a_j| (0 for fewer than two
    estimates): (..., m, 6) -> (...)."""
    x, lead = _stacked(xi, (np.shape(xi)[-2], 6))
    out = np.empty(x.shape[0])
    _spread_kernel(x, float(radius), out)
    return out.reshape(lead) if lead else out[0]


def closest_pair(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The smallest distance between two UAVs and the pair (i < j, indices into the UAV axis)
    of each step: (..., n, 3) positions, or states (..., n, 12), -> three (...) arrays. inf and
    (-1, -1) where fewer than two UAVs have a finite position."""
    shape = np.shape(pos)
    p, lead = _stacked(np.asarray(pos)[..., :3], (shape[-2], 3))
    out, out_i, out_j = np.empty(p.shape[0]), np.empty(p.shape[0], np.int64), np.empty(p.shape[0], np.int64)
    _closest_kernel(p, out, out_i, out_j)
    return out.reshape(lead), out_i.reshape(lead), out_j.reshape(lead)


def min_separation(pos: np.ndarray) -> np.ndarray:
    """min over pairs i < j of |r_i - r_j| of each step: (..., n, 3) (or states) -> (...)."""
    return closest_pair(pos)[0]


def nonfinite(a: np.ndarray, value_dims: int) -> np.ndarray | bool:
    """True where a value is NaN or infinite; the last `value_dims` axes are one value."""
    a = np.asarray(a, dtype=float)
    lead, value = a.shape[:a.ndim - value_dims], a.shape[a.ndim - value_dims:]
    x = np.ascontiguousarray(a).reshape(math.prod(lead), math.prod(value))
    out = np.empty(x.shape[0], dtype=np.bool_)
    _nonfinite_kernel(x, out)
    return out.reshape(lead) if lead else out[0]


def connected_to_leader(adjacency: np.ndarray, leader_links: np.ndarray, uavs: Sequence[int]) -> list[int]:
    """The UAVs of `uavs` with a path to the virtual leader through UAVs of `uavs` only (a UAV
    whose links all went with a lost neighbour holds its estimate: that is the fault, not
    a disagreement of the consensus)."""
    inside = set(uavs)
    reached = [i for i in uavs if leader_links[i]]
    seen = set(reached)
    while reached:
        i = reached.pop()
        for j in np.flatnonzero(adjacency[i]):
            j = int(j)
            if j in inside and j not in seen:
                seen.add(j)
                reached.append(j)
    return [i for i in uavs if i in seen]


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now: a node calls this while it
    starts, so its first step is not the one that pays for it. The wrappers hand the
    kernels C-contiguous float arrays only: one signature each."""
    formation_error(np.zeros((1, 3)), np.zeros((1, 3)))
    estimate_spread(np.zeros((2, 6)), 1.0)
    nonfinite(np.zeros(3), 1)
    closest_pair(np.zeros((2, 3)))
    one_uav_step(np.zeros((1, 12)), np.zeros((1, 3)), np.zeros((1, 6)), np.zeros((2, 6)), 1.0)
