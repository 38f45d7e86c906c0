"""Extreme points of the formation and the acceleration they need (DESIGN.md section 5).

For a point d fixed in the reference frame (world-frame offset d from r_c),
a(d) = r_c'' + omega' x d + omega x (omega x d), omega = W(delta) delta', which is affine
in xi_c'':  a(d) = [I3, -[d]x W] xi_c'' + (W' delta') x d + omega x (omega x d).
"""

from __future__ import annotations

import itertools

import numpy as np
from numba import njit

from uav_consensus.frames import cross3, euler_rate_matrix, euler_rate_matrix_dot, matvec3, rotation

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
    m0, m1, m2 = matvec3(w, ddelta[0], ddelta[1], ddelta[2])  # omega
    e0, e1, e2 = matvec3(wd, ddelta[0], ddelta[1], ddelta[2])  # W' delta'
    rot = rotation(delta)
    for p in range(d_rel.shape[0]):
        if rotate:
            d0, d1, d2 = matvec3(rot, d_rel[p, 0], d_rel[p, 1], d_rel[p, 2])
        else:
            d0, d1, d2 = d_rel[p, 0], d_rel[p, 1], d_rel[p, 2]
        # -[d]x W : column k is -(d x W[:, k]) = W[:, k] x d
        base = 3 * p
        for r in range(3):
            for c in range(6):
                g_out[base + r, c] = 0.0
            g_out[base + r, r] = 1.0
        for k in range(3):
            c0, c1, c2 = cross3(w[0, k], w[1, k], w[2, k], d0, d1, d2)
            g_out[base, 3 + k], g_out[base + 1, 3 + k], g_out[base + 2, 3 + k] = c0, c1, c2
        t0, t1, t2 = cross3(e0, e1, e2, d0, d1, d2)
        v0, v1, v2 = cross3(m0, m1, m2, d0, d1, d2)  # omega x d
        u0, u1, u2 = cross3(m0, m1, m2, v0, v1, v2)  # omega x (omega x d)
        h_out[base], h_out[base + 1], h_out[base + 2] = t0 + u0, t1 + u1, t2 + u2
        v_out[p, 0], v_out[p, 1], v_out[p, 2] = dxi[0] + v0, dxi[1] + v1, dxi[2] + v2


def point_accelerations(xi: np.ndarray, dxi: np.ndarray, ddxi: np.ndarray,
                        d_rel: np.ndarray, rotate: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations (m, 3) and velocities (m, 3) of the points d_rel for one frame state."""
    m = d_rel.shape[0]
    g = np.empty((3 * m, 6))
    h = np.empty(3 * m)
    v = np.empty((m, 3))
    affine_model(xi, dxi, np.ascontiguousarray(d_rel, dtype=float), rotate, g, h, v)
    return (g @ ddxi + h).reshape(m, 3), v
