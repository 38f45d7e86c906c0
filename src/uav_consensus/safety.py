"""Safety barrier certificates: keep UAVs apart whatever the formation law commands.

Wang, Ames & Egerstedt 2017, "Safety barrier certificates for collisions in multirobot
systems", for double integrators p'' = a within the per-axis box |a_k| <= b_k. For UAV i
and a heard UAV j (dp = p_i - p_j, n = dp / d, dv = v_i - v_j, d = |dp|, Ds = radius + inflation_j):

    h_ij = sqrt(4 a (d - Ds)) + dp.dv / d,    a = a(n) = (sum_k n_k^2 / b_k^2)^(-1/2)

a(n) is the braking authority along the pair's line: a(n) n lies in the box (the ellipsoid
with semi-axes b inscribed in it), so a vertical pair brakes with the vertical limit and a
horizontal one with the horizontal limit, not both with the smallest. h_ij >= 0 says the
closing speed can still be braked away within d - Ds when both brake with a(n). The
certificate h' >= -gamma h^3, split half and half between i and j, is a half-space on i's
acceleration (r = sqrt(4 a (d - Ds)); a' = grad a . n', n' = (dv - n (n.dv)) / d, the term
of a line that turns):

    -dp.a_i <= 0.5 (gamma h^3 d - (dp.dv)^2 / d^2 + |dv|^2 + 2 a dp.dv / r + 2 d a' (d - Ds) / r)

`safe_accel` returns the acceleration nearest to the nominal one within those half-spaces
and the per-axis box |a_k| <= box_k, or the nominal one UNCHANGED (bit for bit) when it
violates none. The solver is an exact active-set enumeration in 3-D: the optimum of a
projection onto a polyhedron is the projection onto the affine hull of at most three of
its faces, so the feasible candidate nearest to a_nom among all sets of <= 3 faces is the
optimum. Deterministic (fixed order, no iteration count, no tolerance-driven stopping),
allocation-light and numba-compiled, so the engine and a ROS node give the same bits.
DESIGN.md "Safety filter" says what it guarantees and what it does not.
"""

from __future__ import annotations

import numpy as np
from numba import njit

PASS, FILTERED, ESCAPE, NO_BOX, RELAXED = 0, 1, 2, 3, 4  # safe_accel's result
_TOL = 1e-9  # feasibility slack of a candidate, relative to 1 + |h|
_SING = 1e-12  # a face set whose Gram determinant is below this (relative) is degenerate


@njit(cache=True)
def line_authority(n: np.ndarray, box: np.ndarray) -> float:
    """a(n): the largest acceleration along the unit vector n whose every axis is within box."""
    return 1.0 / np.sqrt((n[0] / box[0]) ** 2 + (n[1] / box[1]) ** 2 + (n[2] / box[2]) ** 2)


@njit(cache=True)
def barrier_rows(p_i: np.ndarray, v_i: np.ndarray, P: np.ndarray, V: np.ndarray, infl: np.ndarray,
                 radius: float, gamma: float, box: np.ndarray, G: np.ndarray, h: np.ndarray,
                 escape: np.ndarray) -> int:
    """Fill G[q] a <= h[q] for every heard UAV q; return how many are inside Ds.

    A UAV inside its Ds has no barrier row (G = 0, h = 0); escape gets the sum of the unit
    vectors away from those UAVs (a coincident one pushes along +z).
    """
    inside = 0
    escape[:] = 0.0
    for q in range(P.shape[0]):
        dp = p_i - P[q]
        dv = v_i - V[q]
        d = np.sqrt(dp[0] * dp[0] + dp[1] * dp[1] + dp[2] * dp[2])
        margin = d - (radius + infl[q])
        G[q, :] = 0.0
        h[q] = 0.0
        if margin <= 1e-9:
            inside += 1
            if d > 0.0:
                escape += dp / d
            else:
                escape[2] += 1.0
            continue
        n = dp / d
        a = line_authority(n, box)
        root = np.sqrt(4.0 * a * margin)
        pv = dp[0] * dv[0] + dp[1] * dv[1] + dp[2] * dv[2]
        hb = root + pv / d
        vv = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]
        turn = 0.0  # a' = -a^3 sum_k n_k n'_k / b_k^2, n' = (dv - n (n.dv)) / d
        for k in range(3):
            turn += n[k] * (dv[k] - n[k] * pv / d) / (d * box[k] * box[k])
        a_dot = -a * a * a * turn
        G[q, :] = -dp
        h[q] = 0.5 * (gamma * hb * hb * hb * d - pv * pv / (d * d) + vv + 2.0 * a * pv / root
                      + 2.0 * d * a_dot * margin / root)
    return inside


@njit(cache=True)
def _feasible(x: np.ndarray, G: np.ndarray, h: np.ndarray, used: np.ndarray) -> bool:
    for q in range(G.shape[0]):
        if used[q] and G[q, 0] * x[0] + G[q, 1] * x[1] + G[q, 2] * x[2] > h[q] + _TOL * (1.0 + abs(h[q])):
            return False
    return True


@njit(cache=True)
def _on_faces(x0: np.ndarray, G: np.ndarray, gram: np.ndarray, res: np.ndarray, f: np.ndarray, nf: int,
              x: np.ndarray) -> bool:
    """x = projection of x0 onto {G[f[t]] x = h[f[t]], t < nf}; False if the faces are degenerate or
    one of them pulls the wrong way (a negative multiplier: not the active set of the nearest
    point, KKT). gram = G G^T and res = G x0 - h, computed once a projection: a candidate is
    then a 3x3 solve from table look-ups (the enumeration runs ~165 candidates for 9 faces)."""
    i0, i1, i2 = f[0], f[1], f[2]
    if nf == 1:
        m00 = gram[i0, i0]
        if m00 <= 0.0:
            return False
        l0, l1, l2 = res[i0] / m00, 0.0, 0.0
    elif nf == 2:
        m00, m01, m11 = gram[i0, i0], gram[i0, i1], gram[i1, i1]
        det = m00 * m11 - m01 * m01
        if abs(det) <= _SING * m00 * m11:
            return False
        l0 = (res[i0] * m11 - m01 * res[i1]) / det
        l1 = (m00 * res[i1] - m01 * res[i0]) / det
        l2 = 0.0
    else:
        m00, m01, m02 = gram[i0, i0], gram[i0, i1], gram[i0, i2]
        m11, m12, m22 = gram[i1, i1], gram[i1, i2], gram[i2, i2]
        c00 = m11 * m22 - m12 * m12
        c01 = m02 * m12 - m01 * m22
        c02 = m01 * m12 - m02 * m11
        det = m00 * c00 + m01 * c01 + m02 * c02
        if abs(det) <= _SING * m00 * m11 * m22:
            return False
        c11 = m00 * m22 - m02 * m02
        c12 = m02 * m01 - m00 * m12
        c22 = m00 * m11 - m01 * m01
        r0, r1, r2 = res[i0], res[i1], res[i2]
        l0 = (c00 * r0 + c01 * r1 + c02 * r2) / det
        l1 = (c01 * r0 + c11 * r1 + c12 * r2) / det
        l2 = (c02 * r0 + c12 * r1 + c22 * r2) / det
    if l0 < 0.0 or l1 < 0.0 or l2 < 0.0:
        return False
    for k in range(3):
        x[k] = x0[k] - l0 * G[i0, k] - l1 * G[i1, k] - l2 * G[i2, k]
    return True


@njit(cache=True)
def project(x0: np.ndarray, G: np.ndarray, h: np.ndarray, used: np.ndarray, out: np.ndarray) -> bool:
    """Nearest point to x0 with G[q] x <= h[q] for every used q (exact, 3-D); False if none."""
    if _feasible(x0, G, h, used):
        out[:] = x0
        return True
    rows = np.flatnonzero(used)
    m = rows.size
    nq = G.shape[0]
    gram = np.empty((nq, nq))
    res = np.empty(nq)
    for a in range(m):
        qa = rows[a]
        res[qa] = G[qa, 0] * x0[0] + G[qa, 1] * x0[1] + G[qa, 2] * x0[2] - h[qa]
        for b in range(a, m):
            qb = rows[b]
            gram[qa, qb] = gram[qb, qa] = G[qa, 0] * G[qb, 0] + G[qa, 1] * G[qb, 1] + G[qa, 2] * G[qb, 2]
    best = np.inf
    x = np.empty(3)
    f = np.zeros(3, dtype=np.int64)
    for a in range(m):  # every set of one, two and three faces, in row order
        for b in range(a, m):
            for c in range(b, m):
                if (b == a) != (c == a) and c != b:
                    continue  # (a, a, c) with c > a: the pair (a, c) is counted as (a, c, c)
                nf = 1 if c == a else (2 if b == c else 3)
                f[0], f[1], f[2] = rows[a], rows[c], rows[c]
                if nf == 3:
                    f[1] = rows[b]
                if not _on_faces(x0, G, gram, res, f, nf, x):
                    continue
                dist = (x[0] - x0[0]) ** 2 + (x[1] - x0[1]) ** 2 + (x[2] - x0[2]) ** 2
                if dist < best and _feasible(x, G, h, used):
                    best = dist
                    out[:] = x
    return best < np.inf


@njit(cache=True)
def safe_accel(a_nom: np.ndarray, p_i: np.ndarray, v_i: np.ndarray, P: np.ndarray, V: np.ndarray,
               infl: np.ndarray, radius: float, gamma: float, a_use: float, box: np.ndarray,
               out: np.ndarray) -> int:
    """Filtered acceleration of UAV i against the heard UAVs (P, V: (m, 3)); returns the case.

    PASS: a_nom violates no barrier row, out = a_nom bit for bit. FILTERED: the projection
    onto rows and box. ESCAPE: some UAV is inside Ds, out = a_use away from it (them).
    NO_BOX: rows and box conflict, the box is dropped. RELAXED: the rows conflict among
    themselves; the least urgent (farthest) UAVs are dropped until they do not.
    """
    m = P.shape[0]
    G = np.zeros((m + 6, 3))
    h = np.zeros(m + 6)
    escape = np.zeros(3)
    if barrier_rows(p_i, v_i, P, V, infl, radius, gamma, box, G, h, escape) > 0:
        norm = np.sqrt(escape[0] ** 2 + escape[1] ** 2 + escape[2] ** 2)
        if norm <= 1e-12:
            escape[:] = 0.0
            escape[2] = 1.0
            norm = 1.0
        out[:] = a_use * escape / norm
        return ESCAPE
    used = np.zeros(m + 6, dtype=np.bool_)
    used[:m] = True
    if _feasible(a_nom, G, h, used):
        out[:] = a_nom
        return PASS
    for k in range(3):  # the box: e_k a <= box_k, -e_k a <= box_k
        G[m + 2 * k, k], h[m + 2 * k] = 1.0, box[k]
        G[m + 2 * k + 1, k], h[m + 2 * k + 1] = -1.0, box[k]
    # the nearest point of the rows alone, when it is inside the box, is the nearest of rows and
    # box (fewer constraints, the same feasible point): 7 candidates for 3 rows instead of 165
    if project(a_nom, G, h, used, out) and _feasible(out, G[m:], h[m:], np.ones(6, dtype=np.bool_)):
        return FILTERED
    used[m:] = True
    if project(a_nom, G, h, used, out):
        return FILTERED
    used[m:] = False
    if project(a_nom, G, h, used, out):
        return NO_BOX
    dist = np.empty(m)
    for q in range(m):
        dist[q] = np.sqrt((p_i[0] - P[q, 0]) ** 2 + (p_i[1] - P[q, 1]) ** 2 + (p_i[2] - P[q, 2]) ** 2)
    for q in np.argsort(-dist, kind="mergesort"):  # farthest first; stable: ties in row order
        used[q] = False
        if project(a_nom, G, h, used, out):
            return RELAXED
    out[:] = a_nom
    return RELAXED
