"""Max-distance consensus (paper eqs. 55-57): agree on the formation's bounding box.

zeta_i = [d_max (3), d_min (3)], initialised to [r_rel,i; r_rel,i]; each step takes the
componentwise max/min over the agent and its neighbours' previous values. It reaches the
global box in at most diameter(G) steps.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def initial_zeta(r_rel: np.ndarray) -> np.ndarray:
    """zeta_i(0) = [r_rel,i; r_rel,i] for offsets (n, 3) -> (n, 6)."""
    return np.hstack([r_rel, r_rel]).astype(float)


def global_zeta(r_rel: np.ndarray) -> np.ndarray:
    """The value every zeta_i converges to: [max_i r_rel,i; min_i r_rel,i]."""
    return np.concatenate([r_rel.max(axis=0), r_rel.min(axis=0)])


@njit(cache=True)
def maxdist_step(zeta_prev: np.ndarray, rows: np.ndarray, ptr: np.ndarray, idx: np.ndarray,
                 zeta_out: np.ndarray) -> None:
    """zeta_out[r] = max/min of zeta_prev[rows[r]] and its neighbours' zeta_prev rows."""
    for r in range(rows.shape[0]):
        i = rows[r]
        for c in range(6):
            zeta_out[r, c] = zeta_prev[i, c]
        for q in range(ptr[r], ptr[r + 1]):
            j = idx[q]
            for c in range(3):
                if zeta_prev[j, c] > zeta_out[r, c]:
                    zeta_out[r, c] = zeta_prev[j, c]
                if zeta_prev[j, c + 3] < zeta_out[r, c + 3]:
                    zeta_out[r, c + 3] = zeta_prev[j, c + 3]


@njit(cache=True)
def combine(zetas: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Max/min merge of zetas[rows] -> (6,), as the VL does with the UAVs linked to it."""
    out = zetas[rows[0]].copy()
    for r in rows[1:]:
        for c in range(3):
            out[c] = max(out[c], zetas[r, c])
            out[c + 3] = min(out[c + 3], zetas[r, c + 3])
    return out
