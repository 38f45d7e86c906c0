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
2. otherwise u = u_0 + lambda (u - u_0) for the largest lambda in [0, 1] a bisection finds
   with a passing plan, from u_0 = the QP's translation with the certified plan's rotation
   when that passes, else u_0 = u_b, the certified plan's next input. lambda = 0 with u_b
   is the certified plan itself, so a step always exists.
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
BISECTION_STEPS = 4  # lambda to 1/16 of the candidate's step
CANDIDATE_TRIES = 3  # plan lengths tried for the QP's input (nearest to the plan in use)
BISECTION_TRIES = 2  # plan lengths tried for each bisection point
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
def _window(p: np.ndarray, c: int, v: float, margin: float) -> tuple[float, float]:
    """Shrunk limits of axis c at velocity v (uav_reference_ctrl.limits.accel_limits)."""
    m, g = p[P_MASS], p[P_G]
    d = drag(p[P_KX + c], v, p[P_QUAD] > 0.5) / m
    if c == 0:
        a = g * np.tan(p[P_THMAX])
    elif c == 1:
        a = g * np.tan(p[P_PHMAX]) / np.cos(p[P_THMAX])
    else:
        return shrink(-d - g, p[P_FMAX] / m - g - d, margin)
    return shrink(-a - d, a - d, margin)


@njit(cache=True)
def rest_of_plan_within_limits(dxi: np.ndarray, u: np.ndarray, radius: float, p: np.ndarray,
                               margin: float) -> bool:
    """A bound that clears the rest of a braking plan at once, whatever the attitude.

    Along the plan delta'' = u (constant) and the rates shrink linearly to 0, so bounds at
    this step hold for every later one: |omega| <= sum |delta'_k| (W has unit columns),
    |W' delta'| <= |alpha'| |(beta', gamma')| + |beta' gamma'|, and every point (|d| <=
    radius) needs at most B = (sum |u_k| + |W' delta'|) radius + |omega|^2 radius on each
    axis, at a velocity within |omega| radius of r' (constant: no translational input).
    The shrunk limits fall with the velocity, so checking [-B, B] against the interval at
    both ends of that range covers all of it.
    """
    da, db, dg = abs(dxi[3]), abs(dxi[4]), abs(dxi[5])
    w = da + db + dg
    wdot = da * np.sqrt(db * db + dg * dg) + db * dg
    bound = (abs(u[3]) + abs(u[4]) + abs(u[5]) + wdot + w * w) * radius
    spread = w * radius
    for c in range(3):
        lo = _window(p, c, dxi[c] - spread, margin)[0]
        hi = _window(p, c, dxi[c] + spread, margin)[1]
        if lo > -bound or hi < bound:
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
    """u0 for one step, then a braking plan of `steps` steps, then cruise: all within limits?

    Each step of the plan is checked exactly, until rest_of_plan_within_limits clears the
    remainder at once (soon, when the rates are small).
    """
    xi, dxi, u = xi0.copy(), dxi0.copy(), u0.copy()
    if not step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin):
        return False
    advance(xi, dxi, u, dt)
    radius = 0.0
    for q in range(pts.shape[0]):
        radius = max(radius, np.sqrt(pts[q, 0] ** 2 + pts[q, 1] ** 2 + pts[q, 2] ** 2))
    for r in range(steps, 0, -1):
        braking_input(dxi, r, dt, u)
        if rest_of_plan_within_limits(dxi, u, radius, p, margin):
            return True
        if not step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin):
            return False
        advance(xi, dxi, u, dt)
    braking_input(dxi, 0, dt, u)
    return step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin)  # cruise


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
        steps = self._plan_for(xi, dxi, u_cand, pts, hint, CANDIDATE_TRIES)
        if steps >= 0:
            self.remaining, self.certified = steps, True
            self._u[:] = u_cand
            return self._u, False
        if not self.certified:  # nothing certified to fall back on: the candidate, flagged
            self.uncertified_steps += 1
            self._u[:] = u_cand
            return self._u, False
        braking_input(dxi, self.remaining, self.dt, self._u_b)
        base, base_steps = self._u_b, max(self.remaining - 1, 0)
        keep_translation = self._u_b.copy()
        keep_translation[:3] = u_cand[:3]  # first try: the QP's translation, the plan's rotation
        steps = self._plan_for(xi, dxi, keep_translation, pts, hint, BISECTION_TRIES)
        if steps >= 0:
            base, base_steps = keep_translation, steps
        self._line_search(xi, dxi, base, base_steps, u_cand, pts)
        self.slowed_steps += 1
        return self._u, True

    def _line_search(self, xi: np.ndarray, dxi: np.ndarray, base: np.ndarray, base_steps: int,
                     target: np.ndarray, pts: np.ndarray) -> None:
        """self._u = base + lambda (target - base) for the largest lambda a bisection certifies.

        base is certified (with a plan of base_steps); so lambda = 0 always is.
        """
        best, best_steps = 0.0, base_steps
        lo, hi = 0.0, 1.0
        trial = np.empty(6)
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            trial[:] = base + mid * (target - base)
            steps = self._plan_for(xi, dxi, trial, pts, max(best_steps, 1), BISECTION_TRIES)
            if steps >= 0:
                lo, best, best_steps = mid, mid, steps
            else:
                hi = mid
        self._u[:] = base + best * (target - base)
        self.remaining = best_steps
