"""Reference-frame consensus laws, one step of each agent from its neighbours' last values.

Discrete semantics (DESIGN.md section 3): the step to k reads the neighbours' values of
step k-1 from `xi_prev`/`dxi_prev`, whose rows are agents (UAVs and, as the last row,
the virtual leader). The engine passes the whole formation; a ROS node passes a small
"world" made of itself and the neighbours it heard from. Both call these kernels.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _dead_reckon(xi_prev, dxi_prev, i, r, dt, xi_out, dxi_out, ddxi_out) -> None:
    """Cut off from every neighbour and the leader: carry on along the last rate."""
    for c in range(6):
        dxi_out[r, c] = dxi_prev[i, c]
        xi_out[r, c] = xi_prev[i, c] + dt * dxi_prev[i, c]
        ddxi_out[r, c] = 0.0


@njit(cache=True)
def _ren_row(xi_prev, dxi_prev, ddxi_prev, i, r, ptr, idx, w, eta, kappa, dt, xi_out, dxi_out, ddxi_out) -> None:
    """Row r (agent i) of the paper's law (ren_step)."""
    for c in range(6):
        acc = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            j = idx[q]
            acc += w[q] * (dxi_prev[j, c] - kappa * (xi_prev[i, c] - xi_prev[j, c]))
        rate = acc / eta
        dxi_out[r, c] = rate
        xi_out[r, c] = xi_prev[i, c] + dt * rate
        acc2 = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            j = idx[q]
            acc2 += w[q] * (ddxi_prev[j, c] - kappa * (dxi_prev[i, c] - dxi_prev[j, c]))
        ddxi_out[r, c] = acc2 / eta


@njit(cache=True)
def _self_weighted_row(xi_prev, dxi_prev, ddxi_prev, i, r, ptr, idx, w, eta, kappa, dt, self_w,
                       xi_out, dxi_out, ddxi_out) -> None:
    """Row r (agent i) of the law with its own last rate in the feed-forward (weight self_w)."""
    for c in range(6):
        ff = self_w * dxi_prev[i, c]
        ff2 = self_w * ddxi_prev[i, c]
        pull = 0.0
        pull2 = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            j = idx[q]
            ff += w[q] * dxi_prev[j, c]
            ff2 += w[q] * ddxi_prev[j, c]
            pull += w[q] * (xi_prev[i, c] - xi_prev[j, c])
            pull2 += w[q] * (dxi_prev[i, c] - dxi_prev[j, c])
        rate = ff / (eta + self_w) - kappa * pull / eta
        dxi_out[r, c] = rate
        xi_out[r, c] = xi_prev[i, c] + dt * rate
        ddxi_out[r, c] = ff2 / (eta + self_w) - kappa * pull2 / eta


@njit(cache=True)
def ren_step(xi_prev: np.ndarray, dxi_prev: np.ndarray, ddxi_prev: np.ndarray, rows: np.ndarray,
             ptr: np.ndarray, idx: np.ndarray, w: np.ndarray, kappa: float, dt: float,
             xi_out: np.ndarray, dxi_out: np.ndarray, ddxi_out: np.ndarray) -> None:
    """Ren (2007) consensus tracking with a time-varying reference, explicit Euler.

    xi_i' = (1/eta_i) sum_j a_ij (xi_j' - kappa (xi_i - xi_j)), the sum running over UAV
    neighbours and the VL (eta_i = sum_j a_ij; the paper's 1/n on the VL term is a typo).
    Its time derivative gives the estimate's acceleration from the neighbours' ones,
    xi_i'' = (1/eta_i) sum_j a_ij (xi_j'' - kappa (xi_i' - xi_j')), all at step k-1, which
    the local controller feeds forward; differencing xi_i' instead would amplify every
    irregular update of realtime mode by 1/dt.
    Agent rows[r] is updated from neighbour list r of the CSR (ptr, idx, w) and written
    to row r of the outputs. A neighbour whose weight is 0 is left out of the sums (eta_i
    renormalised); an agent with no weight left dead-reckons along its own rate.
    """
    for r in range(rows.shape[0]):
        i = rows[r]
        eta = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            eta += w[q]
        if eta == 0.0:
            _dead_reckon(xi_prev, dxi_prev, i, r, dt, xi_out, dxi_out, ddxi_out)
            continue
        _ren_row(xi_prev, dxi_prev, ddxi_prev, i, r, ptr, idx, w, eta, kappa, dt, xi_out, dxi_out, ddxi_out)


@njit(cache=True)
def ren_step_own_weighted(xi_prev: np.ndarray, dxi_prev: np.ndarray, ddxi_prev: np.ndarray, rows: np.ndarray,
                          ptr: np.ndarray, idx: np.ndarray, w: np.ndarray, kappa: float, dt: float,
                          self_w: np.ndarray, xi_out: np.ndarray, dxi_out: np.ndarray, ddxi_out: np.ndarray) -> None:
    """ren_step with agent rows[r]'s own last rate in its rate feed-forward, weight self_w[r] >= 0.

    xi_i' = (s_i xi_i' + sum_j a_ij xi_j') / (eta_i + s_i) - (kappa/eta_i) sum_j a_ij (xi_i - xi_j),
    all at step k-1. Equal rates stay equal (the reference is still tracked without lag at
    constant rate), but the feed-forward matrix (S + A) / (eta + S) has no eigenvalue at -1
    where some s_i > 0 on a connected graph, which in the plain law makes long paths and rings,
    and a group cut off from the leader, diverge at any kappa (uav_consensus.stability). A row
    with s_i = 0 is ren_step's arithmetic exactly. Not in the paper: UavGroup gives s_i the
    configured consensus.rate_self_weight plus the weight of its neighbours that dropped out.
    """
    for r in range(rows.shape[0]):
        i = rows[r]
        eta = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            eta += w[q]
        if eta == 0.0:
            _dead_reckon(xi_prev, dxi_prev, i, r, dt, xi_out, dxi_out, ddxi_out)
        elif self_w[r] == 0.0:
            _ren_row(xi_prev, dxi_prev, ddxi_prev, i, r, ptr, idx, w, eta, kappa, dt, xi_out, dxi_out, ddxi_out)
        else:
            _self_weighted_row(xi_prev, dxi_prev, ddxi_prev, i, r, ptr, idx, w, eta, kappa, dt, self_w[r],
                               xi_out, dxi_out, ddxi_out)


@njit(cache=True)
def ren_step_self_weighted(xi_prev: np.ndarray, dxi_prev: np.ndarray, ddxi_prev: np.ndarray, rows: np.ndarray,
                           ptr: np.ndarray, idx: np.ndarray, w: np.ndarray, kappa: float, dt: float,
                           self_w: float, xi_out: np.ndarray, dxi_out: np.ndarray, ddxi_out: np.ndarray) -> None:
    """ren_step_own_weighted with one own-rate weight self_w for every agent (the switch
    consensus.rate_self_weight, which `auto` sets where the paper's law converges too slowly or
    not at all: FormationGraph.ren_spectral_radius)."""
    ren_step_own_weighted(xi_prev, dxi_prev, ddxi_prev, rows, ptr, idx, w, kappa, dt,
                          np.full(rows.shape[0], self_w), xi_out, dxi_out, ddxi_out)


@njit(cache=True)
def pinned_step(xi_prev: np.ndarray, dxi_prev: np.ndarray, rows: np.ndarray, ptr: np.ndarray, idx: np.ndarray,
                w: np.ndarray, kappa: float, dt: float,
                xi_out: np.ndarray, dxi_out: np.ndarray, ddxi_out: np.ndarray) -> None:
    """First-order pinned consensus without rate feed-forward (the `traditional` variant).

    xi_i' = -(kappa/eta_i) sum_j a_ij (xi_i - xi_j), same neighbours and normalisation as
    ren_step, so the two differ only in the missing xi_j' terms; its derivative
    xi_i'' = -(kappa/eta_i) sum_j a_ij (xi_i' - xi_j') is the acceleration.
    """
    for r in range(rows.shape[0]):
        i = rows[r]
        eta = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            eta += w[q]
        if eta == 0.0:
            _dead_reckon(xi_prev, dxi_prev, i, r, dt, xi_out, dxi_out, ddxi_out)
            continue
        for c in range(6):
            acc = 0.0
            for q in range(ptr[r], ptr[r + 1]):
                j = idx[q]
                acc += w[q] * (xi_prev[i, c] - xi_prev[j, c])
            rate = -kappa * acc / eta
            dxi_out[r, c] = rate
            xi_out[r, c] = xi_prev[i, c] + dt * rate
            acc2 = 0.0
            for q in range(ptr[r], ptr[r + 1]):
                acc2 += w[q] * (dxi_prev[i, c] - dxi_prev[idx[q], c])
            ddxi_out[r, c] = -kappa * acc2 / eta


def exact_ren_rates(xi: np.ndarray, xi_c: np.ndarray, dxi_c: np.ndarray,
                    adjacency: np.ndarray, leader_links: np.ndarray, kappa: float) -> np.ndarray:
    """Continuous-time Ren rates solved jointly (every agent sees the others' *current* rates).

    Solves (D + B - A) xi' = -kappa (L + B) xi + B 1 (xi_c' + kappa xi_c); used to check the
    law's convergence at rate kappa, not by the step-wise engine.
    """
    a, b = adjacency, leader_links
    m = np.diag(a.sum(axis=1) + b) - a
    lb = np.diag(a.sum(axis=1)) - a + np.diag(b)
    rhs = -kappa * lb @ xi + np.outer(b, dxi_c + kappa * xi_c)
    return np.linalg.solve(m, rhs)
