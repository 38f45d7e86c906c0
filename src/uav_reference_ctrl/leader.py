"""Virtual leader: reference PD(+I) controller with the QP correction (DESIGN.md section 5).

u_r    = xi_r'' + k_d (xi_r' - xi_c') + k_p (xi_r - xi_c) (+ k_i int(xi_r - xi_c))
xi_c'' = u_r + c_a, c_a from CorrectionQP so the extreme points stay within the limits.
The controlled reference is integrated exactly for xi_c'' held over the period.
Pure Python/numpy: the in-process engine and the ROS virtual-leader node both call step().
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_reference_ctrl.accel_model import affine_model, extreme_points
from uav_reference_ctrl.qp import STATUS_INACTIVE, CorrectionQP
from uav_sim.vehicle import accel_limits


@dataclass(frozen=True)
class ReferenceCtrlSettings:
    """Gains and options of the reference controller (see config/README in docs)."""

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


@dataclass
class LeaderOutput:
    ddxi_c: np.ndarray
    u_r: np.ndarray
    c_a: np.ndarray
    status: int


def shrink(lo: np.ndarray, hi: np.ndarray, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Keep `fraction` of the authority in each direction free for the UAVs' own tracking.

    Both ends move towards c = clip(0, lo, hi) (zero acceleration, or the feasible value
    nearest to it): lo + f (c - lo), hi - f (hi - c). Relative to zero, so an asymmetric
    interval such as [-g, f_max/m - g] keeps its scarce upward authority in proportion.
    """
    c = np.clip(0.0, lo, hi)
    return lo + fraction * (c - lo), hi - fraction * (hi - c)


class VirtualLeader:
    """State (xi_c, xi_c', integral) and one step of the reference controller."""

    def __init__(self, settings: ReferenceCtrlSettings, vehicle_packed: np.ndarray,
                 xi0: np.ndarray, dxi0: np.ndarray | None = None):
        self.settings = settings
        self.p = vehicle_packed
        self.xi = np.array(xi0, dtype=float)
        self.dxi = np.zeros(6) if dxi0 is None else np.array(dxi0, dtype=float)
        self.integral = np.zeros(6)
        self._qp: CorrectionQP | None = None
        self._n_points = 8 if settings.extreme_points == "box8" else 2
        m = self._n_points
        self._g = np.empty((3 * m, 6))
        self._h = np.empty(3 * m)
        self._v = np.empty((m, 3))
        self._a_pos = np.empty((m, 3))
        self._a_neg = np.empty((m, 3))
        self.qp_solves = 0
        self.qp_infeasible = 0

    def _qp_solver(self) -> CorrectionQP:
        if self._qp is None:  # built on first need: passthrough runs never pay for OSQP
            self._qp = CorrectionQP(self.settings.weights, 3 * self._n_points)
        return self._qp

    def step(self, dt: float, xi_r: np.ndarray, dxi_r: np.ndarray, ddxi_r: np.ndarray,
             zeta: np.ndarray) -> LeaderOutput:
        """Advance (xi_c, xi_c') by dt from the reference at the start of the period."""
        s = self.settings
        err = xi_r - self.xi
        u_r = ddxi_r + s.kd * (dxi_r - self.dxi) + s.kp * err
        if np.any(s.ki):
            u_r = u_r + s.ki * self.integral
        c_a, status = self._correction(u_r, zeta)
        ddxi_c = u_r + c_a
        self.integral += dt * err
        self.xi += dt * self.dxi + 0.5 * dt * dt * ddxi_c
        self.dxi += dt * ddxi_c
        return LeaderOutput(ddxi_c, u_r, c_a, status)

    def _correction(self, u_r: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, int]:
        s = self.settings
        d_rel = extreme_points(zeta, s.extreme_points, s.include_origin)
        affine_model(self.xi, self.dxi, d_rel, s.rotate_offsets, self._g, self._h, self._v)
        if s.drag_at_point:
            accel_limits(self._v, self.p, self._a_pos, self._a_neg)
        else:
            centre = np.tile(self.dxi[:3], (self._n_points, 1))
            accel_limits(centre, self.p, self._a_pos, self._a_neg)
        lo, hi = shrink(self._a_neg.ravel(), self._a_pos.ravel(), s.limit_margin)
        a0 = self._g @ u_r + self._h
        if np.all(a0 >= lo + s.trigger_margin) and np.all(a0 <= hi - s.trigger_margin):
            return np.zeros(6), STATUS_INACTIVE
        res = self._qp_solver().solve(self._g, lo - a0, hi - a0)
        self.qp_solves += 1
        if res.status >= 2:
            self.qp_infeasible += 1
        return res.c_a, res.status
