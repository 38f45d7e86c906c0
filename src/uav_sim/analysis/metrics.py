"""Scoring of a run: every metric of DESIGN.md section 6, defined once, here.

The functions read only recorded arrays (positions, desired positions, the references
and the QP status), so an in-process trajectory and a recorded bag score identically.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from uav_consensus.frames import frame_positions
from uav_consensus.maxdist import global_zeta
from uav_reference_ctrl.accel_model import affine_model, extreme_points
from uav_reference_ctrl.qp import governor_failed
from uav_sim.core.vehicle import accel_limits

if TYPE_CHECKING:
    from uav_sim.config.scenario import Scenario
    from uav_sim.engine.inproc import Trajectory

METRIC_KEYS = (
    "whole_time_s", "whole_time_settled", "recovery_time_s", "recovery_settled",
    "max_interval_error_m", "min_separation_m", "separation_ok", "J_total", "rms_error_m",
    "max_error_m", "final_error_m", "final_task_error_m", "accel_violation_s", "max_accel_excess",
    "qp_infeasible_steps", "qp_active_steps",
)

#: Paper Table 2 (MATLAB; compare trends, not digits).
PAPER_TABLE2 = {
    "proposed": {"whole_time_s": 10.0, "recovery_time_s": 2.98, "max_interval_m": 0.65},
    "no_ref": {"whole_time_s": 12.0, "recovery_time_s": 5.31, "max_interval_m": 0.74},
    "traditional": {"whole_time_s": 12.0, "recovery_time_s": 5.01, "max_interval_m": 0.73},
}

VIOLATION_TOL = 1e-6  # m/s^2, round-off allowance when comparing with a limit


def adjacent_pairs(formation: np.ndarray, rel_tol: float = 0.01) -> list[tuple[int, int]]:
    """Formation-adjacent pairs: each UAV with its nearest neighbour(s) in the nominal shape."""
    n = formation.shape[0]
    dist = np.linalg.norm(formation[:, None] - formation[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    pairs = set()
    for i in range(n):
        for j in np.flatnonzero(dist[i] <= dist[i].min() * (1 + rel_tol)):
            pairs.add((min(i, int(j)), max(i, int(j))))
    return sorted(pairs)


def settle_time(t: np.ndarray, err: np.ndarray, tol: float, start: int = 0) -> tuple[float, bool]:
    """Earliest t[k] (k >= start) after which err stays <= tol to the end.

    Returns (time, settled); an error still above tol at the last sample gives the last
    time and settled = False.
    """
    above = np.flatnonzero(err[start:] > tol)
    if above.size == 0:
        return float(t[start]), True
    last = start + int(above[-1])
    if last == len(t) - 1:
        return float(t[-1]), False
    return float(t[last + 1]), True


def required_accelerations(xi_c: np.ndarray, dxi_c: np.ndarray, ddxi_c: np.ndarray,
                           formation: np.ndarray, vehicle_packed: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Acceleration the formation's true extreme points need, and their limits.

    Always the correct model (all 8 box vertices of the true formation, rotated with the
    frame, drag at each point's velocity), whatever the controller assumed. Step k uses the
    frame state of k-1 and the xi_c'' applied over (k-1, k]. Returns (K, 8, 3) arrays
    accel, a_pos, a_neg for k = 1..K.
    """
    d_rel = extreme_points(global_zeta(formation), "box8")
    m = d_rel.shape[0]
    steps = xi_c.shape[0] - 1
    acc = np.empty((steps, m, 3))
    a_pos = np.empty((steps, m, 3))
    a_neg = np.empty((steps, m, 3))
    _required_kernel(np.ascontiguousarray(xi_c, dtype=float), np.ascontiguousarray(dxi_c, dtype=float),
                     np.ascontiguousarray(ddxi_c, dtype=float), d_rel, vehicle_packed, acc, a_pos, a_neg)
    return acc, a_pos, a_neg


@njit(cache=True)
def _required_kernel(xi_c, dxi_c, ddxi_c, d_rel, p, acc, a_pos, a_neg) -> None:
    m = d_rel.shape[0]
    g = np.empty((3 * m, 6))
    h = np.empty(3 * m)
    v = np.empty((m, 3))
    for k in range(acc.shape[0]):
        affine_model(xi_c[k], dxi_c[k], d_rel, True, g, h, v)
        for r in range(3 * m):
            a = h[r]
            for c in range(6):
                a += g[r, c] * ddxi_c[k + 1, c]
            acc[k, r // 3, r % 3] = a
        accel_limits(v, p, a_pos[k], a_neg[k])


def score(t: np.ndarray, pos: np.ndarray, r_d: np.ndarray, xi_r: np.ndarray,
          xi_c: np.ndarray, dxi_c: np.ndarray, ddxi_c: np.ndarray, qp_status: np.ndarray,
          formation: np.ndarray, vehicle_packed: np.ndarray, *, whole_tol: float = 0.1,
          recovery_tol: float | None = None, separation_floor: float = 0.2,
          disturbance_onset: float | None = None,
          pairs: list[tuple[int, int]] | None = None, everyone: np.ndarray | None = None) -> dict[str, float]:
    """All metrics of one run (see METRIC_KEYS and DESIGN.md section 6).

    everyone: a fault's run, scored over the UAVs that flew every step (pos): the positions of
    every UAV (NaN while one was absent), so that min_separation_m counts the others while they flew.
    """
    dt = float(t[1] - t[0])
    pairs = list(pairs) if pairs else adjacent_pairs(formation)
    nominal = np.array([np.linalg.norm(formation[i] - formation[j]) for i, j in pairs])
    if recovery_tol is None:
        recovery_tol = 0.05 * float(nominal.min())

    r_task = frame_positions(xi_r, formation)
    task_err = np.linalg.norm(pos - r_task, axis=2).max(axis=1)
    whole, whole_ok = settle_time(t, task_err, whole_tol)

    err_vec = pos - r_d
    err = np.linalg.norm(err_vec, axis=2)
    e_max = err.max(axis=1)
    onset = 0.0 if disturbance_onset is None else disturbance_onset
    k_d = min(int(math.ceil(onset / dt - 1e-9)), len(t) - 1)
    rec_t, rec_ok = settle_time(t, e_max, recovery_tol, k_d)

    ii, jj = np.array(pairs).T
    spans = np.linalg.norm(pos[:, ii] - pos[:, jj], axis=2)
    interval_err = float(np.abs(spans - nominal).max())
    min_sep = min_separation(pos)
    if everyone is not None:
        min_sep = min(min_sep, min_separation(everyone, absent_ok=True))  # NaN (a blown-up run) stays NaN

    l1 = np.abs(err_vec).sum(axis=2).sum(axis=1)
    j_total = float(np.sum(0.5 * (l1[1:] + l1[:-1])) * dt)

    acc, a_pos, a_neg = required_accelerations(xi_c, dxi_c, ddxi_c, formation, vehicle_packed)
    excess = np.maximum(acc - a_pos, a_neg - acc).max(axis=(1, 2))
    violating = excess > VIOLATION_TOL

    return {
        "whole_time_s": whole,
        "whole_time_settled": whole_ok,
        "recovery_time_s": rec_t - float(t[k_d]),
        "recovery_settled": rec_ok,
        "max_interval_error_m": interval_err,
        "min_separation_m": min_sep,
        "separation_ok": bool(min_sep >= separation_floor),
        "J_total": j_total,
        "rms_error_m": float(np.sqrt(np.mean(err**2))),
        "max_error_m": float(e_max.max()),
        "final_error_m": float(e_max[-1]),
        "final_task_error_m": float(task_err[-1]),
        "accel_violation_s": float(violating.sum() * dt),
        "max_accel_excess": float(max(excess.max(), 0.0)),
        "qp_infeasible_steps": int(np.sum(governor_failed(qp_status))),
        "qp_active_steps": int(np.sum(qp_status > 0)),
    }


def min_separation(pos: np.ndarray, absent_ok: bool = False) -> float:
    """The smallest distance between two UAVs over a run, pos (K+1, n, 3). absent_ok: a NaN
    position is a UAV absent at that step (a fault's gap), left out of that step's pairs;
    otherwise it makes the result NaN. inf for fewer than two UAVs (or none ever together)."""
    iu, ju = np.triu_indices(pos.shape[1], 1)
    if not iu.size:
        return math.inf
    d = np.linalg.norm(pos[:, iu] - pos[:, ju], axis=2)
    if absent_ok:
        d = d[~np.isnan(d)]
    return float(d.min()) if d.size else math.inf


def score_scenario(s: Scenario, t: np.ndarray, pos: np.ndarray, r_d: np.ndarray, xi_r: np.ndarray, xi_c: np.ndarray,
                   dxi_c: np.ndarray, ddxi_c: np.ndarray, qp_status: np.ndarray,
                   everyone: np.ndarray | None = None) -> dict[str, float]:
    """score() with the scenario's formation, vehicle and scoring settings."""
    sc = s.scoring
    onset = sc.disturbance_onset
    if onset is None:
        onset = s.reference.first_rotation_onset() or 0.0
    return score(t, pos, r_d, xi_r, xi_c, dxi_c, ddxi_c, qp_status, s.formation, s.vehicle.packed(),
                 whole_tol=sc.whole_tol, recovery_tol=sc.recovery_tol, separation_floor=sc.separation_floor,
                 disturbance_onset=onset, pairs=list(sc.adjacent_pairs) if sc.adjacent_pairs else None,
                 everyone=everyone)


def score_trajectory(traj: Trajectory) -> dict[str, float]:
    """Metrics of an in-process Trajectory."""
    return score_scenario(traj.scenario, traj.t, traj.pos, traj.r_d, traj.xi_r, traj.xi_c, traj.dxi_c,
                          traj.ddxi_c, traj.qp_status)
