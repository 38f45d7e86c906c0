"""Reference-frame kinematics: Z-Y-X Euler rotation, W(delta), desired positions.

xi = [x_c, y_c, z_c, alpha, beta, gamma]; R(delta) = Rz(gamma) Ry(beta) Rx(alpha)
maps the reference frame to the world (paper eq. 54); omega = W(delta) delta' is the
world-frame angular velocity of that frame (paper eq. 62).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def rotation(delta: np.ndarray) -> np.ndarray:
    """R = Rz(gamma) Ry(beta) Rx(alpha) for delta = [alpha, beta, gamma]."""
    sa, ca = np.sin(delta[0]), np.cos(delta[0])
    sb, cb = np.sin(delta[1]), np.cos(delta[1])
    sg, cg = np.sin(delta[2]), np.cos(delta[2])
    r = np.empty((3, 3))
    r[0, 0] = cg * cb
    r[0, 1] = cg * sb * sa - sg * ca
    r[0, 2] = cg * sb * ca + sg * sa
    r[1, 0] = sg * cb
    r[1, 1] = sg * sb * sa + cg * ca
    r[1, 2] = sg * sb * ca - cg * sa
    r[2, 0] = -sb
    r[2, 1] = cb * sa
    r[2, 2] = cb * ca
    return r


@njit(cache=True)
def euler_rate_matrix(delta: np.ndarray) -> np.ndarray:
    """W(delta) with omega = W delta' (paper eq. 62)."""
    sb, cb = np.sin(delta[1]), np.cos(delta[1])
    sg, cg = np.sin(delta[2]), np.cos(delta[2])
    w = np.zeros((3, 3))
    w[0, 0], w[0, 1] = cg * cb, -sg
    w[1, 0], w[1, 1] = sg * cb, cg
    w[2, 0], w[2, 2] = -sb, 1.0
    return w


@njit(cache=True)
def euler_rate_matrix_dot(delta: np.ndarray, ddelta: np.ndarray) -> np.ndarray:
    """dW/dt along delta(t) with rate ddelta (gives omega' = W delta'' + W' delta', eq. 63)."""
    sb, cb = np.sin(delta[1]), np.cos(delta[1])
    sg, cg = np.sin(delta[2]), np.cos(delta[2])
    db, dg = ddelta[1], ddelta[2]
    w = np.zeros((3, 3))
    w[0, 0] = -sg * dg * cb - cg * sb * db
    w[0, 1] = -cg * dg
    w[1, 0] = cg * dg * cb - sg * sb * db
    w[1, 1] = -sg * dg
    w[2, 0] = -cb * db
    return w


@njit(cache=True)
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True)
def desired_states(xi: np.ndarray, dxi: np.ndarray, ddxi: np.ndarray, r_rel: np.ndarray,
                   r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray) -> None:
    """Desired position, velocity and acceleration of each UAV from its frame estimate.

    r_d_i = r_c,i + R(delta_i) r_rel,i (paper eq. 54), v_d_i = r_c,i' + omega_i x off_i,
    a_d_i = r_c,i'' + omega_i' x off_i + omega_i x (omega_i x off_i), off_i = R(delta_i) r_rel,i.
    xi, dxi, ddxi (n, 6), r_rel (n, 3); writes r_d, v_d, a_d (n, 3).
    """
    for i in range(xi.shape[0]):
        delta = xi[i, 3:]
        off = rotation(delta) @ r_rel[i]
        w = euler_rate_matrix(delta)
        omega = w @ dxi[i, 3:]
        omega_dot = w @ ddxi[i, 3:] + euler_rate_matrix_dot(delta, dxi[i, 3:]) @ dxi[i, 3:]
        w_off = cross(omega, off)
        centripetal = cross(omega, w_off)
        tangential = cross(omega_dot, off)
        for j in range(3):
            r_d[i, j] = xi[i, j] + off[j]
            v_d[i, j] = dxi[i, j] + w_off[j]
            a_d[i, j] = ddxi[i, j] + tangential[j] + centripetal[j]


def frame_positions(xi: np.ndarray, r_rel: np.ndarray) -> np.ndarray:
    """Positions r_c + R(delta) r_rel for a time series xi (K, 6) and offsets (n, 3) -> (K, n, 3)."""
    out = np.empty((xi.shape[0], r_rel.shape[0], 3))
    _frame_positions(np.ascontiguousarray(xi, dtype=float), np.ascontiguousarray(r_rel, dtype=float), out)
    return out


@njit(cache=True)
def _frame_positions(xi: np.ndarray, r_rel: np.ndarray, out: np.ndarray) -> None:
    for k in range(xi.shape[0]):
        rot = rotation(xi[k, 3:])
        for i in range(r_rel.shape[0]):
            for a in range(3):
                out[k, i, a] = xi[k, a] + rot[a, 0] * r_rel[i, 0] + rot[a, 1] * r_rel[i, 1] + rot[a, 2] * r_rel[i, 2]
