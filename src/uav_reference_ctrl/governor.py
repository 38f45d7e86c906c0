"""Braking governor: the one-step QP's correction, kept only where a way to stop is certified.

The paper's QP (`qp1`) checks this step's extreme-point accelerations only. It lets the
frame's rates grow until the velocity terms (omega x (omega x d), (W' delta') x d, the
drag at the points' speed) alone exceed the limits, and from then on no correction is
feasible. This governor keeps an invariant instead: after every step there is a known
*braking plan* that satisfies every limit (less the margin) at every step until the
rotation has stopped, and the frame can then cruise at its velocity for ever.

Braking plan from a state (xi, xi'), with r steps to go: no translational acceleration,
and the Euler rates brought to zero in equal decrements, xi_rot'' = -xi_rot' / (r dt).
It is checked by simulating it exactly (the same integration as the virtual leader) and
evaluating the affine acceleration model of every extreme point at every step; the last
check, with zero input at zero rotation rate, holds for ever after (constant velocity,
constant attitude). Stopping the translation too is then feasible at any deceleration up
to the authority at rest times (1 - limit_margin) on each axis (docs/DESIGN.md).

Each step (filter):
1. the candidate u = u_r + c_a of the one-step QP is kept when a braking plan from the
   state it leads to passes for some length in BRAKE_TIMES_S;
2. otherwise u = u_b + lambda (u - u_b), with u_b the certified plan's next input, for the
   largest lambda in [0, 1] a bisection finds with a passing plan; lambda = 0 is the
   certified plan itself, so a step always exists.
Recursive feasibility follows: the certified plan's tail is itself certified. It holds
while the extreme points stay those it was certified for; when the max-distance consensus
reports a larger box, the plan is checked again, and a state it no longer covers is
flagged (STATUS_UNCERTIFIED) until a passing plan is found.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uav_consensus.frames import cross3
from uav_reference_ctrl.limits import P_FMAX, P_G, P_KX, P_KY, P_KZ, P_MASS, P_PHMAX, P_QUAD, P_THMAX, drag, shrink

BRAKE_TIMES_S = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2)  # braking-plan lengths tried, shortest first
BISECTION_STEPS = 5  # lambda to 1/32 of the candidate's step
BISECTION_TRIES = 2  # plan lengths tried for each bisection point (nearest to the plan in use)
CHECK_TOL = 1e-9  # m/s^2: round-off allowance of a plan's limit checks


@njit(cache=True)
def step_within_limits(xi: np.ndarray, dxi: np.ndarray, u: np.ndarray, pts: np.ndarray, p: np.ndarray,
                       rotate: bool, drag_at_point: bool, margin: float) -> bool:
    """Every point's acceleration for input u at this state within the shrunk limits.

    The model of uav_reference_ctrl.accel_model.affine_model, evaluated directly (no G
    matrix, the trigonometry once): a(d) = r'' + omega' x d + omega x (omega x d), with
    omega = W delta', omega' = W delta'' + W' delta', at the velocity r' + omega x d.
    """
    sa, ca = np.sin(xi[3]), np.cos(xi[3])
    sb, cb = np.sin(xi[4]), np.cos(xi[4])
    sg, cg = np.sin(xi[5]), np.cos(xi[5])
    da, db, dg = dxi[3], dxi[4], dxi[5]
    w0, w1, w2 = cg * cb * da - sg * db, sg * cb * da + cg * db, -sb * da + dg  # omega
    # omega' = W delta'' + W' delta'
    e0 = cg * cb * u[3] - sg * u[4] + (-sg * dg * cb - cg * sb * db) * da - cg * dg * db
    e1 = sg * cb * u[3] + cg * u[4] + (cg * dg * cb - sg * sb * db) * da - sg * dg * db
    e2 = -sb * u[3] + u[5] - cb * db * da
    m, g, quad = p[P_MASS], p[P_G], p[P_QUAD] > 0.5
    auth = (g * np.tan(p[P_THMAX]), g * np.tan(p[P_PHMAX]) / np.cos(p[P_THMAX]), p[P_FMAX] / m - g)
    k = (p[P_KX], p[P_KY], p[P_KZ])
    for q in range(pts.shape[0]):
        x, y, z = pts[q, 0], pts[q, 1], pts[q, 2]
        if rotate:
            x, y, z = (cg * cb * x + (cg * sb * sa - sg * ca) * y + (cg * sb * ca + sg * sa) * z,
                       sg * cb * x + (sg * sb * sa + cg * ca) * y + (sg * sb * ca - cg * sa) * z,
                       -sb * x + cb * sa * y + cb * ca * z)
        f0, f1, f2 = cross3(w0, w1, w2, x, y, z)  # omega x d
        c0, c1, c2 = cross3(w0, w1, w2, f0, f1, f2)
        t0, t1, t2 = cross3(e0, e1, e2, x, y, z)
        vel = (dxi[0] + f0, dxi[1] + f1, dxi[2] + f2) if drag_at_point else (dxi[0], dxi[1], dxi[2])
        acc = (u[0] + t0 + c0, u[1] + t1 + c1, u[2] + t2 + c2)
        for c in range(3):  # uav_reference_ctrl.limits.accel_limits, one point and axis at a time
            d = drag(k[c], vel[c], quad) / m
            if c < 2:
                lo, hi = shrink(-auth[c] - d, auth[c] - d, margin)
            else:
                lo, hi = shrink(-d - g, auth[2] - d, margin)
            if not (lo - CHECK_TOL <= acc[c] <= hi + CHECK_TOL):  # NaN fails too
                return False
    return True


@njit(cache=True)
def advance(xi: np.ndarray, dxi: np.ndarray, u: np.ndarray, dt: float) -> None:
    """Exact update for u held over dt (the virtual leader's own integration)."""
    for c in range(6):
        xi[c] += dt * dxi[c] + 0.5 * dt * dt * u[c]
        dxi[c] += dt * u[c]


@njit(cache=True)
def braking_input(dxi: np.ndarray, remaining: int, dt: float, out: np.ndarray) -> None:
    """The plan's input with `remaining` steps to go (0: cruise, no input at all)."""
    for c in range(6):
        out[c] = 0.0
    if remaining > 0:
        for c in range(3, 6):
            out[c] = -dxi[c] / (remaining * dt)


@njit(cache=True)
def plan_passes(xi0: np.ndarray, dxi0: np.ndarray, u0: np.ndarray, steps: int, dt: float, pts: np.ndarray,
                p: np.ndarray, rotate: bool, drag_at_point: bool, margin: float) -> bool:
    """u0 for one step, then a braking plan of `steps` steps, then cruise: all within limits?"""
    xi, dxi, u = xi0.copy(), dxi0.copy(), u0.copy()
    if not step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin):
        return False
    advance(xi, dxi, u, dt)
    for r in range(steps, 0, -1):
        braking_input(dxi, r, dt, u)
        if not step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin):
            return False
        advance(xi, dxi, u, dt)
    braking_input(dxi, 0, dt, u)
    return step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin)


class BrakingGovernor:
    """Keeps the virtual leader's input where a braking plan is certified (see module doc)."""

    def __init__(self, vehicle_packed: np.ndarray, dt: float, rotate: bool, drag_at_point: bool, margin: float):
        self.p, self.dt = vehicle_packed, dt
        self.rotate, self.drag_at_point, self.margin = rotate, drag_at_point, margin
        self.ladder = tuple(sorted({max(1, round(t / dt)) for t in BRAKE_TIMES_S}))
        self.remaining = 0  # steps left of the certified plan (0: cruising, nothing to brake)
        self.certified = True  # the frame starts at rest: the plan "cruise" holds
        self._pts: np.ndarray | None = None  # extreme points the plan was certified for
        self._u_b = np.zeros(6)
        self._u = np.zeros(6)
        self.slowed_steps = 0
        self.uncertified_steps = 0

    def _plan_for(self, xi: np.ndarray, dxi: np.ndarray, u: np.ndarray, pts: np.ndarray, hint: int,
                  tries: int) -> int:
        """Length of a passing braking plan after input u, or -1 when none of those tried passes.

        Lengths are tried nearest to `hint` first (the plan in use: the next one is most
        likely of about its length), at most `tries` of them.
        """
        rates_after = dxi[3:] + self.dt * u[3:]
        if not rates_after.any():
            return 0 if plan_passes(xi, dxi, u, 0, self.dt, pts, self.p, self.rotate, self.drag_at_point,
                                    self.margin) else -1
        order = sorted(self.ladder, key=lambda n: (abs(np.log(n / max(hint, 1))), n))
        for steps in order[:tries]:
            if plan_passes(xi, dxi, u, steps, self.dt, pts, self.p, self.rotate, self.drag_at_point, self.margin):
                return steps
        return -1

    def _check_points(self, xi: np.ndarray, dxi: np.ndarray, pts: np.ndarray) -> None:
        """A changed set of extreme points: does the certified plan still hold for them?"""
        if self._pts is not None and self._pts.shape == pts.shape and np.array_equal(self._pts, pts):
            return
        self._pts = pts.copy()
        if self.certified:
            braking_input(dxi, self.remaining, self.dt, self._u_b)
            self.certified = plan_passes(xi, dxi, self._u_b, max(self.remaining - 1, 0), self.dt, pts, self.p,
                                         self.rotate, self.drag_at_point, self.margin)

    def filter(self, xi: np.ndarray, dxi: np.ndarray, u_cand: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, bool]:
        """The input to apply and whether it was slowed; self.certified says if a plan holds.

        xi, dxi: the frame state at the start of the step; u_cand: the QP's xi_c''; pts (m, 3):
        the distinct extreme points in the reference frame. The returned array is a buffer.
        """
        self._check_points(xi, dxi, pts)
        hint = max(self.remaining - 1, 1)
        steps = self._plan_for(xi, dxi, u_cand, pts, hint, len(self.ladder))
        if steps >= 0:
            self.remaining, self.certified = steps, True
            self._u[:] = u_cand
            return self._u, False
        if not self.certified:  # nothing certified to fall back on: the candidate, flagged
            self.uncertified_steps += 1
            self._u[:] = u_cand
            return self._u, False
        braking_input(dxi, self.remaining, self.dt, self._u_b)
        best, best_steps = 0.0, max(self.remaining - 1, 0)
        lo, hi = 0.0, 1.0
        trial = np.empty(6)
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            trial[:] = self._u_b + mid * (u_cand - self._u_b)
            steps = self._plan_for(xi, dxi, trial, pts, best_steps or hint, BISECTION_TRIES)
            if steps >= 0:
                lo, best, best_steps = mid, mid, steps
            else:
                hi = mid
        self._u[:] = self._u_b + best * (u_cand - self._u_b)
        self.remaining = best_steps
        self.slowed_steps += 1
        return self._u, True
