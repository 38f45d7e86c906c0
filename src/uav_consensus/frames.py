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
def matvec3(m: np.ndarray, x0: float, x1: float, x2: float) -> tuple[float, float, float]:
    """m @ x for a 3x3 m, as a tuple: no BLAS call and no heap array in the hot loops."""
    return (m[0, 0] * x0 + m[0, 1] * x1 + m[0, 2] * x2,
            m[1, 0] * x0 + m[1, 1] * x1 + m[1, 2] * x2,
            m[2, 0] * x0 + m[2, 1] * x1 + m[2, 2] * x2)


@njit(cache=True)
def cross3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> tuple[float, float, float]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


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
        rot = rotation(delta)
        w = euler_rate_matrix(delta)
        wd = euler_rate_matrix_dot(delta, dxi[i, 3:])
        o0, o1, o2 = matvec3(rot, r_rel[i, 0], r_rel[i, 1], r_rel[i, 2])
        m0, m1, m2 = matvec3(w, dxi[i, 3], dxi[i, 4], dxi[i, 5])  # omega
        p0, p1, p2 = matvec3(w, ddxi[i, 3], ddxi[i, 4], ddxi[i, 5])
        q0, q1, q2 = matvec3(wd, dxi[i, 3], dxi[i, 4], dxi[i, 5])
        n0, n1, n2 = p0 + q0, p1 + q1, p2 + q2  # omega'
        f0, f1, f2 = cross3(m0, m1, m2, o0, o1, o2)  # omega x off
        c0, c1, c2 = cross3(m0, m1, m2, f0, f1, f2)  # centripetal
        t0, t1, t2 = cross3(n0, n1, n2, o0, o1, o2)  # tangential
        r_d[i, 0], r_d[i, 1], r_d[i, 2] = xi[i, 0] + o0, xi[i, 1] + o1, xi[i, 2] + o2
        v_d[i, 0], v_d[i, 1], v_d[i, 2] = dxi[i, 0] + f0, dxi[i, 1] + f1, dxi[i, 2] + f2
        a_d[i, 0] = ddxi[i, 0] + t0 + c0
        a_d[i, 1] = ddxi[i, 1] + t1 + c1
        a_d[i, 2] = ddxi[i, 2] + t2 + c2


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
