"""Extreme points of the formation and the acceleration they need (DESIGN.md section 5).

For a point d fixed in the reference frame (world-frame offset d from r_c),
a(d) = r_c'' + omega' x d + omega x (omega x d), omega = W(delta) delta', which is affine
in xi_c'':  a(d) = [I3, -[d]x W] xi_c'' + (W' delta') x d + omega x (omega x d).
"""

from __future__ import annotations

import itertools

import numpy as np
from numba import njit

from uav_consensus.frames import cross, euler_rate_matrix, euler_rate_matrix_dot, rotation

EXTREME_POINT_MODES = ("box8", "corners2")

_BOX_SIGNS = np.array(list(itertools.product((0, 1), repeat=3)), dtype=np.int64)  # 8 x 3


@njit(cache=True)
def extreme_points_into(zeta: np.ndarray, box8: bool, include_origin: bool, out: np.ndarray) -> None:
    """Kernel form of extreme_points: writes 8 (box8) or 2 (corners2) rows into out."""
    if not box8:
        for c in range(3):
            out[0, c] = zeta[c]
            out[1, c] = zeta[3 + c]
        return
    for p in range(8):
        for c in range(3):
            hi, lo = zeta[c], zeta[3 + c]
            if include_origin:
                hi, lo = max(hi, 0.0), min(lo, 0.0)
            out[p, c] = hi if _BOX_SIGNS[p, c] == 1 else lo


def extreme_points(zeta: np.ndarray, mode: str = "box8", include_origin: bool = False) -> np.ndarray:
    """Points in the reference frame that bound the formation, from zeta = [d_max; d_min].

    box8: the 8 vertices of the bounding box (right for any 3-D formation).
    corners2: d_max and d_min only (the paper; right only for a line through the origin).
    include_origin (box8 only): grow the box to contain the frame origin r_c. While the
    max-distance consensus has not yet converged (the first diameter(G) steps) the VL
    knows only part of the box, and without this the QP can "fix" a known point by
    rotating the frame, which overloads the points it does not know yet.
    """
    if mode not in EXTREME_POINT_MODES:
        raise ValueError(f"unknown extreme_points mode {mode!r} (expected one of {EXTREME_POINT_MODES})")
    out = np.empty((8 if mode == "box8" else 2, 3))
    extreme_points_into(np.asarray(zeta, dtype=float), mode == "box8", include_origin, out)
    return out


@njit(cache=True)
def affine_model(xi: np.ndarray, dxi: np.ndarray, d_rel: np.ndarray, rotate: bool,
                 g_out: np.ndarray, h_out: np.ndarray, v_out: np.ndarray) -> None:
    """Stack the affine model of every extreme point: a = G xi'' + h.

    d_rel (m, 3) in the reference frame; rotated into the world with R(delta) when rotate
    (the paper uses d unrotated). Writes g_out (3m, 6), h_out (3m,) and the points'
    velocities v_out (m, 3) = r_c' + omega x d, at which the drag in the limits is taken.
    """
    delta = xi[3:]
    ddelta = dxi[3:]
    w = euler_rate_matrix(delta)
    wd = euler_rate_matrix_dot(delta, ddelta)
    omega = w @ ddelta
    wdd = wd @ ddelta
    rot = rotation(delta)
    for p in range(d_rel.shape[0]):
        d = rot @ d_rel[p] if rotate else d_rel[p].copy()
        # -[d]x W : column k is -(d x W[:, k]) = W[:, k] x d
        base = 3 * p
        for r in range(3):
            for c in range(6):
                g_out[base + r, c] = 0.0
            g_out[base + r, r] = 1.0
        for k in range(3):
            col = cross(w[:, k].copy(), d)
            for r in range(3):
                g_out[base + r, 3 + k] = col[r]
        t1 = cross(wdd, d)
        t2 = cross(omega, cross(omega, d))
        wv = cross(omega, d)
        for r in range(3):
            h_out[base + r] = t1[r] + t2[r]
            v_out[p, r] = dxi[r] + wv[r]


def point_accelerations(xi: np.ndarray, dxi: np.ndarray, ddxi: np.ndarray,
                        d_rel: np.ndarray, rotate: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations (m, 3) and velocities (m, 3) of the points d_rel for one frame state."""
    m = d_rel.shape[0]
    g = np.empty((3 * m, 6))
    h = np.empty(3 * m)
    v = np.empty((m, 3))
    affine_model(xi, dxi, np.ascontiguousarray(d_rel, dtype=float), rotate, g, h, v)
    return (g @ ddxi + h).reshape(m, 3), v
