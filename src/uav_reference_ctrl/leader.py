"""Virtual leader: reference PD(+I) controller with the QP correction (DESIGN.md section 5).

u_r    = xi_r'' + k_d (xi_r' - xi_c') + k_p (xi_r - xi_c) (+ k_i int(xi_r - xi_c))
xi_c'' = u_r + c_a, c_a from CorrectionQP so the extreme points stay within the limits.
The controlled reference is integrated exactly for xi_c'' held over the period.
Pure Python/numpy: the in-process engine and the ROS virtual-leader node both call step().
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from uav_reference_ctrl.accel_model import affine_model, extreme_points_into
from uav_reference_ctrl.governor import BrakingGovernor
from uav_reference_ctrl.limits import accel_limits, shrink
from uav_reference_ctrl.qp import (  # osqp itself loads on first use
    STATUS_INACTIVE,
    STATUS_RELAXED,
    STATUS_SLOWED,
    STATUS_SOLVED,
    STATUS_UNCERTIFIED,
    CorrectionQP,
)

GOVERNORS = ("brake", "qp1")
BRAKE_QP_MAX_ITER = 400  # the braking governor certifies whatever the QP gives: a late iterate will do


@dataclass(frozen=True)
class ReferenceCtrlSettings:
    """Gains and options of the reference controller (keys and defaults: docs/scenarios.md)."""

    enabled: bool = True
    kp: np.ndarray = field(default_factory=lambda: np.full(6, 4.0))
    kd: np.ndarray = field(default_factory=lambda: np.full(6, 6.0))
    ki: np.ndarray = field(default_factory=lambda: np.zeros(6))
    weights: np.ndarray = field(default_factory=lambda: np.ones(6))
    extreme_points: str = "box8"
    rotate_offsets: bool = True
    include_origin: bool = True  # box8: grow the box to contain r_c itself (see extreme_points)
    drag_at_point: bool = True
    limit_margin: float = 0.3  # fraction of the authority kept free for tracking (see shrink)
    trigger_margin: float = 0.05  # m/s^2: solve the QP only this close to a limit
    governor: str = "brake"  # brake: QP kept where a braking plan is certified; qp1: the paper's QP alone


@dataclass
class LeaderOutput:
    ddxi_c: np.ndarray
    u_r: np.ndarray
    c_a: np.ndarray
    status: int


@njit(cache=True)
def pd_command(xi_r: np.ndarray, dxi_r: np.ndarray, ddxi_r: np.ndarray, xi: np.ndarray,
               dxi: np.ndarray, integral: np.ndarray, kp: np.ndarray, kd: np.ndarray,
               ki: np.ndarray, u_r: np.ndarray) -> None:
    """u_r = xi_r'' + k_d (xi_r' - xi_c') + k_p (xi_r - xi_c) + k_i int(xi_r - xi_c)."""
    for c in range(6):
        u_r[c] = (ddxi_r[c] + kd[c] * (dxi_r[c] - dxi[c]) + kp[c] * (xi_r[c] - xi[c])
                  + ki[c] * integral[c])


@njit(cache=True)
def integrate(xi: np.ndarray, dxi: np.ndarray, integral: np.ndarray, xi_r: np.ndarray,
              ddxi: np.ndarray, dt: float) -> None:
    """Exact update of (xi_c, xi_c') for xi_c'' held over dt, and of the PD's integral."""
    for c in range(6):
        integral[c] += dt * (xi_r[c] - xi[c])
        xi[c] += dt * dxi[c] + 0.5 * dt * dt * ddxi[c]
        dxi[c] += dt * ddxi[c]


@njit(cache=True)
def correction_bounds(xi: np.ndarray, dxi: np.ndarray, zeta: np.ndarray, u_r: np.ndarray,
                      p: np.ndarray, box8: bool, include_origin: bool, rotate: bool,
                      drag_at_point: bool, limit_margin: float, trigger_margin: float,
                      pts: np.ndarray, g: np.ndarray, h: np.ndarray, v: np.ndarray,
                      a_pos: np.ndarray, a_neg: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Constraint rows of the correction QP, lo <= G c_a <= hi; True when any is near a limit.

    G, h: affine model of the extreme points from zeta; limits at each point's velocity
    (or at the frame centre's when not drag_at_point), shrunk by limit_margin.
    """
    extreme_points_into(zeta, box8, include_origin, pts)
    affine_model(xi, dxi, pts, rotate, g, h, v)
    if not drag_at_point:
        for q in range(v.shape[0]):
            v[q, 0], v[q, 1], v[q, 2] = dxi[0], dxi[1], dxi[2]
    accel_limits(v, p, a_pos, a_neg)
    active = False
    for q in range(v.shape[0]):
        for c in range(3):
            r = 3 * q + c
            a0 = h[r]
            for j in range(6):
                a0 += g[r, j] * u_r[j]
            l, u = shrink(a_neg[q, c], a_pos[q, c], limit_margin)
            lo[r] = l - a0
            hi[r] = u - a0
            if a0 < l + trigger_margin or a0 > u - trigger_margin:
                active = True
    return active


@njit(cache=True)
def first_occurrence(pts: np.ndarray, p: int) -> bool:
    """No earlier row of pts equals row p."""
    for q in range(p):  # noqa: SIM110  (numba compiles no generator into all())
        if pts[q, 0] == pts[p, 0] and pts[q, 1] == pts[p, 1] and pts[q, 2] == pts[p, 2]:
            return False
    return True


@njit(cache=True)
def distinct_rows(pts: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  g_out: np.ndarray, lo_out: np.ndarray, hi_out: np.ndarray) -> int:
    """Copy the constraint rows of the distinct extreme points; returns the row count.

    Coincident points give identical rows (same G, same limits at the same velocity): a
    planar or line formation has 4 or 6 of its 8 box vertices twice. Dropping the copies
    leaves the QP's solution unchanged and its KKT system smaller.
    """
    n = 0
    for p in range(pts.shape[0]):
        if not first_occurrence(pts, p):
            continue
        for r in range(3 * p, 3 * p + 3):
            for c in range(6):
                g_out[n, c] = g[r, c]
            lo_out[n] = lo[r]
            hi_out[n] = hi[r]
            n += 1
    return n


@njit(cache=True)
def distinct_points(pts: np.ndarray, out: np.ndarray) -> int:
    """Copy the distinct rows of pts into out (first occurrence order); returns their count."""
    n = 0
    for p in range(pts.shape[0]):
        if first_occurrence(pts, p):
            out[n, 0], out[n, 1], out[n, 2] = pts[p, 0], pts[p, 1], pts[p, 2]
            n += 1
    return n


class VirtualLeader:
    """State (xi_c, xi_c', integral) and one step of the reference controller."""

    def __init__(self, settings: ReferenceCtrlSettings, vehicle_packed: np.ndarray,
                 xi0: np.ndarray, dxi0: np.ndarray | None = None):
        self.settings = settings
        self.p = vehicle_packed
        self.xi = np.array(xi0, dtype=float)
        self.dxi = np.zeros(6) if dxi0 is None else np.array(dxi0, dtype=float)
        self.integral = np.zeros(6)
        self._qps: dict[int, CorrectionQP] = {}  # per row count, built on first need
        self._n_points = 8 if settings.extreme_points == "box8" else 2
        m = self._n_points
        self._g = np.empty((3 * m, 6))
        self._h = np.empty(3 * m)
        self._v = np.empty((m, 3))
        self._a_pos = np.empty((m, 3))
        self._a_neg = np.empty((m, 3))
        self._pts = np.empty((m, 3))
        self._lo = np.empty(3 * m)
        self._hi = np.empty(3 * m)
        self._g_rows = np.empty((3 * m, 6))  # the rows of distinct points only
        self._lo_rows = np.empty(3 * m)
        self._hi_rows = np.empty(3 * m)
        self._u_r = np.empty(6)  # step outputs: reused, valid until the next step
        self._c_a = np.zeros(6)
        self._ddxi_c = np.empty(6)
        self.qp_solves = 0
        self.qp_infeasible = 0
        self._governor: BrakingGovernor | None = None  # made at the first step, which knows dt
        self._distinct = np.empty((m, 3))

    def prepare(self) -> None:
        """Set OSQP up now for every row count the QP can have (3 per distinct extreme point):
        a node does this before its first, timed, step, and a set-up costs as much as several
        steps."""
        for points in range(1, self._n_points + 1):
            self._qp_solver(3 * points)

    def _qp_solver(self, n_rows: int) -> CorrectionQP:
        qp = self._qps.get(n_rows)
        if qp is None:
            if self.settings.governor == "brake":  # the governor checks the result: no slack, fewer iterations
                qp = CorrectionQP(self.settings.weights, n_rows, max_iter=BRAKE_QP_MAX_ITER, slack=False)
            else:
                qp = CorrectionQP(self.settings.weights, n_rows)
            self._qps[n_rows] = qp
        return qp

    def step(self, dt: float, xi_r: np.ndarray, dxi_r: np.ndarray, ddxi_r: np.ndarray,
             zeta: np.ndarray) -> LeaderOutput:
        """Advance (xi_c, xi_c') by dt from the reference at the start of the period.

        The output's arrays are buffers of this object, overwritten by the next step.
        """
        s = self.settings
        u_r, ddxi_c = self._u_r, self._ddxi_c
        pd_command(xi_r, dxi_r, ddxi_r, self.xi, self.dxi, self.integral, s.kp, s.kd, s.ki, u_r)
        c_a, status = self._correction(u_r, zeta)
        np.add(u_r, c_a, out=ddxi_c)
        if s.governor == "brake":
            status = self._govern(dt, u_r, c_a, status)
        integrate(self.xi, self.dxi, self.integral, xi_r, ddxi_c, dt)
        return LeaderOutput(ddxi_c, u_r, c_a, status)

    def _govern(self, dt: float, u_r: np.ndarray, c_a: np.ndarray, status: int) -> int:
        """Keep xi_c'' where a braking plan is certified (uav_reference_ctrl.governor)."""
        gov = self._governor
        if gov is None:
            s = self.settings
            gov = self._governor = BrakingGovernor(self.p, dt, s.rotate_offsets, s.drag_at_point, s.limit_margin)
        m = distinct_points(self._pts, self._distinct)
        u, slowed = gov.filter(self.xi, self.dxi, self._ddxi_c, self._distinct[:m])
        self._ddxi_c[:] = u
        np.subtract(u, u_r, out=c_a)
        if not gov.certified:
            return STATUS_UNCERTIFIED
        if slowed:
            return STATUS_SLOWED
        return STATUS_SOLVED if status == STATUS_RELAXED else status  # unconverged, but certified

    def _correction(self, u_r: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, int]:
        s = self.settings
        active = correction_bounds(self.xi, self.dxi, zeta, u_r, self.p, self._n_points == 8,
                                   s.include_origin, s.rotate_offsets, s.drag_at_point,
                                   s.limit_margin, s.trigger_margin, self._pts, self._g, self._h,
                                   self._v, self._a_pos, self._a_neg, self._lo, self._hi)
        c_a = self._c_a
        if not active:
            c_a.fill(0.0)
            return c_a, STATUS_INACTIVE
        n = distinct_rows(self._pts, self._g, self._lo, self._hi, self._g_rows, self._lo_rows, self._hi_rows)
        res = self._qp_solver(n).solve(self._g_rows[:n], self._lo_rows[:n], self._hi_rows[:n])
        self.qp_solves += 1
        if res.status >= 2:
            self.qp_infeasible += 1
        c_a[:] = res.c_a
        return c_a, res.status
