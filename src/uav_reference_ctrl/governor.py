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

Each step (govern_step):
1. the candidate u = u_r + c_a of the one-step QP, its translation cut per axis at the
   speed where drag would leave less than the margin of the authority (speed_limits), is
   kept when a braking plan from the state it leads to passes for a length in
   BRAKE_TIMES_S (up to CANDIDATE_TRIES of them, nearest to the plan in use first);
2. otherwise u = u_0 + lambda (u - u_0) for the largest lambda in [0, 1] a bisection finds
   with a passing plan, from u_0 = the QP's translation with the certified plan's rotation
   when that passes, else u_0 = u_b, the certified plan's next input. lambda = 0 with u_b
   is the certified plan itself, so a step always exists.
The search stops at WORK_BUDGET point checks: the time a step takes is bounded, and only
optimality, not safety, depends on it.
Recursive feasibility follows: the certified plan's tail is itself certified. It holds
while the extreme points stay those it was certified for; when the max-distance consensus
reports a larger box, the plan is checked again, and a state it no longer covers is
flagged (STATUS_UNCERTIFIED) until a passing plan is found. docs/DESIGN.md gives the
argument in full.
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
WORK_BUDGET = 2000  # point checks a step may spend on plans; then the best input found so far
CHECK_TOL = 1e-6  # m/s^2: round-off allowance of a plan's limit checks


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
def cruise_keeps_reserve(v: np.ndarray, p: np.ndarray, margin: float) -> bool:
    """At constant velocity v (no rotation), does drag leave `margin` of the authority at rest
    free in both directions on every axis, for the UAVs' own tracking?

    The proportional shrink keeps zero acceleration feasible up to the speed at which drag
    takes all of the authority; the UAVs then have nothing left to catch up with. This is
    the speed limit the braking plans end on.
    """
    m, g = p[P_MASS], p[P_G]
    quad = p[P_QUAD] > 0.5
    for c in range(3):
        d = drag(p[P_KX + c], v[c], quad) / m
        if c == 2:
            up, down = p[P_FMAX] / m - g, g
        else:
            up = down = g * np.tan(p[P_THMAX]) if c == 0 else g * np.tan(p[P_PHMAX]) / np.cos(p[P_THMAX])
        if not (d <= (1.0 - margin) * up + CHECK_TOL and -d <= (1.0 - margin) * down + CHECK_TOL):
            return False
    return True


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
    if not cruise_keeps_reserve(dxi[:3], p, margin):  # the plan ends cruising at r'
        return False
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
                p: np.ndarray, rotate: bool, drag_at_point: bool, margin: float,
                work: np.ndarray | None = None, budget: int = 0) -> bool:
    """u0 for one step, then a braking plan of `steps` steps, then cruise: all within limits?

    Each step of the plan is checked exactly, until rest_of_plan_within_limits clears the
    remainder at once (soon, when the rates are small). work[0], when given, counts the
    point checks done; past `budget` the plan counts as failed (the governor's time bound).
    """
    if work is not None:
        work[0] += pts.shape[0]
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
        if work is not None:
            work[0] += pts.shape[0]
            if work[0] > budget:
                return False
        if not step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin):
            return False
        advance(xi, dxi, u, dt)
    braking_input(dxi, 0, dt, u)
    return (step_within_limits(xi, dxi, u, pts, p, rotate, drag_at_point, margin)  # cruise
            and cruise_keeps_reserve(dxi[:3], p, margin))


def speed_limits(p: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(up, down) per axis: the speeds at which drag takes (1 - margin) of the authority at
    rest in the direction that opposes it (cruise_keeps_reserve in closed form)."""
    m, g = p[P_MASS], p[P_G]
    ax, ay = g * np.tan(p[P_THMAX]), g * np.tan(p[P_PHMAX]) / np.cos(p[P_THMAX])
    opposing_up = np.array([ax, ay, p[P_FMAX] / m - g])  # authority against drag when moving +
    opposing_down = np.array([ax, ay, g])  # when moving -: drag pushes +, gravity's side is g
    k = np.array([p[P_KX], p[P_KY], p[P_KZ]])
    with np.errstate(divide="ignore"):
        force_up, force_down = (1.0 - margin) * opposing_up * m / k, (1.0 - margin) * opposing_down * m / k
    if p[P_QUAD] > 0.5:
        return np.sqrt(force_up), np.sqrt(force_down)
    return force_up, force_down


@njit(cache=True)
def within_speed_limits(dxi: np.ndarray, u: np.ndarray, dt: float, v_up: np.ndarray, v_down: np.ndarray,
                        out: np.ndarray) -> None:
    """u with each translational component cut so that the speed after the step stays within
    speed_limits (or, already beyond, does not grow): the plans end cruising there, and a
    line search would otherwise hold every axis back for the one at its limit."""
    for c in range(6):
        out[c] = u[c]
    for c in range(3):
        v_next = dxi[c] + dt * u[c]
        if v_next > v_up[c] and u[c] > 0.0:
            out[c] = max(0.0, (v_up[c] - dxi[c]) / dt)
        elif v_next < -v_down[c] and u[c] < 0.0:
            out[c] = min(0.0, (-v_down[c] - dxi[c]) / dt)


@njit(cache=True)
def plan_length(xi: np.ndarray, dxi: np.ndarray, u: np.ndarray, pts: np.ndarray, p: np.ndarray, dt: float,
                rotate: bool, drag_at_point: bool, margin: float, ladder: np.ndarray, hint: int, tries: int,
                work: np.ndarray, budget: int) -> int:
    """Length of a passing braking plan after input u, or -1 when none of those tried passes.

    Lengths are tried nearest to `hint` (on a log scale) first: the plan in use says how
    long the next one will about be. At most `tries` of them, and none once work[0] has
    reached the budget.
    """
    moving = False
    for c in range(3, 6):
        if dxi[c] + dt * u[c] != 0.0:
            moving = True
    if not moving:
        return 0 if plan_passes(xi, dxi, u, 0, dt, pts, p, rotate, drag_at_point, margin, work, budget + 1) else -1
    n = ladder.shape[0]
    used = np.zeros(n, dtype=np.bool_)
    h = np.log(max(hint, 1))
    for _ in range(min(tries, n)):
        pick, best = -1, np.inf
        for j in range(n):
            d = abs(np.log(ladder[j]) - h)
            if not used[j] and d < best:
                pick, best = j, d
        used[pick] = True
        if work[0] >= budget:
            return -1
        if plan_passes(xi, dxi, u, ladder[pick], dt, pts, p, rotate, drag_at_point, margin, work, budget):
            return ladder[pick]
    return -1


@njit(cache=True)
def govern_step(xi: np.ndarray, dxi: np.ndarray, u_cand: np.ndarray, pts: np.ndarray, p: np.ndarray, dt: float,
                rotate: bool, drag_at_point: bool, margin: float, ladder: np.ndarray, v_up: np.ndarray,
                v_down: np.ndarray, remaining: int, certified: bool, u_out: np.ndarray) -> tuple[int, int, int]:
    """One step of the governor (module doc); returns (plan length now, outcome, point checks).

    Outcome 0: the QP's input kept; 1: slowed towards the certified plan; 2: no certified
    plan to fall back on, the QP's input applied as it is.
    """
    cand = np.empty(6)
    work = np.zeros(1, dtype=np.int64)
    within_speed_limits(dxi, u_cand, dt, v_up, v_down, cand)
    hint = max(remaining - 1, 1)
    steps = plan_length(xi, dxi, cand, pts, p, dt, rotate, drag_at_point, margin, ladder, hint, CANDIDATE_TRIES,
                        work, WORK_BUDGET)
    if steps >= 0 or not certified:
        u_out[:] = cand
        return (steps, 0, work[0]) if steps >= 0 else (remaining, 2, work[0])
    base = np.empty(6)
    braking_input(dxi, remaining, dt, base)
    base_steps = max(remaining - 1, 0)
    trial = base.copy()
    trial[:3] = cand[:3]  # first try: the QP's translation with the plan's rotation
    steps = plan_length(xi, dxi, trial, pts, p, dt, rotate, drag_at_point, margin, ladder, hint, BISECTION_TRIES,
                        work, WORK_BUDGET)
    if steps >= 0:
        base[:], base_steps = trial, steps
    best, best_steps, lo, hi = 0.0, base_steps, 0.0, 1.0  # base is certified: lambda = 0 always is
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        for c in range(6):
            trial[c] = base[c] + mid * (cand[c] - base[c])
        steps = plan_length(xi, dxi, trial, pts, p, dt, rotate, drag_at_point, margin, ladder,
                            max(best_steps, 1), BISECTION_TRIES, work, WORK_BUDGET)
        if steps >= 0:
            lo, best, best_steps = mid, mid, steps
        else:
            hi = mid
    for c in range(6):
        u_out[c] = base[c] + best * (cand[c] - base[c])
    return best_steps, 1, work[0]


class BrakingGovernor:
    """Keeps the virtual leader's input where a braking plan is certified (see module doc)."""

    def __init__(self, vehicle_packed: np.ndarray, dt: float, rotate: bool, drag_at_point: bool, margin: float):
        self.p, self.dt = vehicle_packed, dt
        self.rotate, self.drag_at_point, self.margin = rotate, drag_at_point, margin
        self.ladder = np.array(sorted({max(1, round(t / dt)) for t in BRAKE_TIMES_S}), dtype=np.int64)
        self.v_up, self.v_down = speed_limits(vehicle_packed, margin)
        self.remaining = 0  # steps left of the certified plan (0: cruising, nothing to brake)
        self.certified = True  # the frame starts at rest: the plan "cruise" holds
        self._pts: np.ndarray | None = None  # extreme points the plan was certified for
        self._u_b = np.zeros(6)
        self._u = np.zeros(6)
        self.slowed_steps = 0
        self.uncertified_steps = 0
        self.last_work = 0  # point checks the last step spent on plans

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
        self.remaining, outcome, self.last_work = govern_step(xi, dxi, u_cand, pts, self.p, self.dt, self.rotate,
                                              self.drag_at_point, self.margin, self.ladder, self.v_up,
                                              self.v_down, self.remaining, self.certified, self._u)
        if outcome == 0:
            self.certified = True
        elif outcome == 2:
            self.uncertified_steps += 1
        else:
            self.slowed_steps += 1
        return self._u, outcome == 1
