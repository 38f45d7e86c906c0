"""Health of a run: did it fail? Each check is defined once, here (numpy and numba, no ROS).

A run is unhealthy when any of these happened:

- formation error: max_i |r_i - r_i^d| above `max_error_m`;
- spread of the frame estimates: max over pairs of UAVs of |p_i - p_j| + R |a_i - a_j|
  (p: the position part of xi, a: its Euler angles, R: the formation's radius, the largest
  |r_rel,i|, so an angle disagreement counts by how far it moves the outermost desired
  position) above `max_spread_m`;
- a non-finite value in the UAV states, desired positions, estimates or the leader's
  reference;
- a governor step that failed (`uav_reference_ctrl.qp.governor_failed`: the correction
  broke the limits, or had no certified way to stop);
- separation: two of the UAVs scored closer than the scenario's `scoring.separation_floor`
  (0.2 m by default; 0 switches the check off), the floor that the `separation_ok` metric
  is judged against. The reason names the pair, the time and the distance of the closest pass.

The bounds default to max(DEFAULT_FLOOR_M, DEFAULT_DIAMETERS x the formation's diameter),
20 m for the paper's 4 m line. Its fault runs stay inside: a UAV whose only neighbour was
killed holds its estimate while the others fly on (cut off from the leader, it is left out
of the spread: connected_to_leader), and once a respawned neighbour brings it back it flies
the whole gap to catch up (3 m after a lockstep respawn; 17 m in a realtime run whose
respawn took 13 s on a loaded machine). A divergence grows exponentially and passes the
bound within a second or two. A scenario's `health: {max_error_m, max_spread_m}` section
overrides them.

The checks themselves, numba kernels over arrays, are in uav_sim.core.health_checks (their
names are re-exported here). `HealthMonitor` is the incremental form: a node feeds it one
step at a time. `assess` is the offline form over recorded arrays (time first); it feeds the
same monitor many steps at once, so both forms run the same code and give the same reasons.
The separation check needs the positions of every UAV scored, which no single node has: in a
ROS 2 run it is the recorded bag's check (uav_sim.records.bagio.bag_health, through assess),
which is the same code the in-process engine runs on its own record.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uav_msgs_py.topics import uav_name
from uav_reference_ctrl.qp import governor_failed
from uav_sim.core.health_checks import (
    closest_pair,
    connected_to_leader,
    estimate_spread,
    formation_error,
    min_separation,
    nonfinite,
    one_uav_step,
    warm_up,
)

__all__ = [
    "CHUNK_STEPS", "DEFAULT_DIAMETERS", "DEFAULT_FLOOR_M", "HEALTHY", "NONFINITE_KINDS", "Health", "HealthLimits",
    "HealthMonitor", "assess", "closest_pair", "connected_to_leader", "default_limits", "estimate_spread",
    "formation_diameter", "formation_error", "formation_radius", "limits_for", "merge", "min_separation",
    "monitor_for", "nonfinite", "one_uav_step", "record_fields", "warm_up",
]

DEFAULT_FLOOR_M = 20.0
DEFAULT_DIAMETERS = 5.0


@dataclass(frozen=True)
class Health:
    """Verdict on a run (or a node's part of it): healthy, else short human reasons."""

    healthy: bool = True
    reasons: tuple[str, ...] = ()

    @property
    def summary(self) -> str:
        """The reasons in one line ('' when healthy)."""
        return "; ".join(self.reasons)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (a node's report carries it)."""
        return {"healthy": self.healthy, "reasons": list(self.reasons)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Health:
        """Back from to_dict."""
        return cls(bool(d.get("healthy", True)), tuple(str(r) for r in d.get("reasons", ())))


HEALTHY = Health()


@dataclass(frozen=True)
class HealthLimits:
    """Bounds of the two growing checks, m."""

    max_error_m: float
    max_spread_m: float


def formation_diameter(formation: np.ndarray) -> float:
    """Largest distance between two UAVs of the nominal formation."""
    f = np.asarray(formation, dtype=float)
    return float(np.linalg.norm(f[:, None] - f[None], axis=2).max())


def formation_radius(formation: np.ndarray) -> float:
    """Largest |r_rel,i|: how far an angle of 1 rad moves the outermost desired position."""
    return float(np.linalg.norm(np.asarray(formation, dtype=float), axis=1).max())


def default_limits(formation: np.ndarray) -> HealthLimits:
    """max(DEFAULT_FLOOR_M, DEFAULT_DIAMETERS x diameter) for both bounds."""
    bound = max(DEFAULT_FLOOR_M, DEFAULT_DIAMETERS * formation_diameter(formation))
    return HealthLimits(bound, bound)


def limits_for(s: Any) -> HealthLimits:
    """The bounds of a Scenario: its `health` section where given, else default_limits."""
    d = default_limits(s.formation)
    h = getattr(s, "health", None)
    err = getattr(h, "max_error_m", None)
    spread = getattr(h, "max_spread_m", None)
    return HealthLimits(d.max_error_m if err is None else float(err),
                        d.max_spread_m if spread is None else float(spread))


# --- incremental form --------------------------------------------------------------------

@dataclass
class _Finding:
    first: int | None = None  # first step it was seen
    count: int = 0  # steps it was seen on
    worst: float = -math.inf

    def note(self, ks: int | np.ndarray, bad: bool | np.ndarray, values: float | np.ndarray | None = None) -> None:
        """Steps ks, where the check failed (bad), and the checked values (the worst is kept)."""
        if not isinstance(bad, np.ndarray):  # one step: no array work (a node calls this every step)
            if values is not None and float(values) > self.worst:  # NaN is never worse: it has a check of its own
                self.worst = float(values)
            if bad:
                self.count += 1
                self.first = int(ks) if self.first is None else min(self.first, int(ks))
            return
        if values is not None and np.size(values):
            w = float(np.fmax.reduce(np.ravel(values)))
            if w > self.worst:
                self.worst = w
        where = np.flatnonzero(bad)
        if where.size:
            self.count += int(where.size)
            first = int(np.asarray(ks)[where[0]])
            self.first = first if self.first is None else min(self.first, first)


@dataclass
class _Closest:
    """The closest pass of two UAVs so far, and the steps below the separation floor."""

    distance: float = math.inf
    step: int | None = None
    pair: tuple[int, int] = (-1, -1)  # UAV indices of the whole formation
    below: int = 0  # steps below the floor

    def note(self, ks: int | np.ndarray, pos: np.ndarray, floor: float, uav_ids: Sequence[int] | None) -> None:
        """Steps ks of positions pos ((n, 3) or (K, n, 3); states too); uav_ids: the UAVs' indices."""
        d, i, j = closest_pair(pos)
        w = int(np.argmin(d)) if d.ndim else 0
        dist = float(d.flat[w])
        self.below += int(np.count_nonzero(d < floor))
        if dist < self.distance:
            ids = range(np.shape(pos)[-2]) if uav_ids is None else uav_ids
            self.distance, self.step = dist, int(np.ravel(ks)[w])
            self.pair = (int(ids[int(i.flat[w])]), int(ids[int(j.flat[w])]))


NONFINITE_KINDS = ("state", "desired position", "estimate", "reference")
_GOVERNOR_FAILED: dict[int, bool] = {}  # status -> governor_failed(status)
CHUNK_STEPS = 4096  # assess feeds the monitor this many steps at a time (bounded memory)


@dataclass
class HealthMonitor:
    """Health checks fed step by step (a node) or all steps at once (assess).

    Every method takes k (a step, or an array of steps) and the matching arrays: one step's
    values, or the steps' values stacked on a leading axis. What a method is not given is
    not checked.
    """

    limits: HealthLimits
    dt: float
    radius: float
    error_armed: bool = True  # False: the error check waits until the error is first within its bound
    separation_floor_m: float = 0.0  # scoring.separation_floor; 0: separation is not checked
    findings: dict[str, _Finding] = field(default_factory=dict)
    closest: _Closest = field(default_factory=_Closest)

    def _finding(self, key: str) -> _Finding:
        f = self.findings.get(key)
        if f is None:
            f = self.findings[key] = _Finding()
        return f

    def catching_up(self) -> None:
        """A UAV that rejoins from where it was left (a respawn) is catching up, not diverging:
        its error check waits until its error is first within the bound."""
        self.error_armed = False

    def error(self, k: int | np.ndarray, pos: np.ndarray, r_d: np.ndarray) -> None:
        """Formation error of one step ((n, 3) arrays) or of many ((K, n, 3))."""
        e = formation_error(pos, r_d)
        bound = self.limits.max_error_m
        if self.error_armed:
            self._finding("error").note(k, e > bound, e)
            return
        armed = np.maximum.accumulate(np.atleast_1d(e <= bound))  # from the first step within the bound
        self.error_armed = bool(armed[-1])
        if isinstance(e, np.ndarray):
            self._finding("error").note(np.asarray(k)[armed], (e > bound)[armed], e[armed])
        elif self.error_armed:
            self._finding("error").note(k, False, e)

    def spread(self, k: int | np.ndarray, xi: np.ndarray) -> None:
        """Spread of the frame estimates of the UAVs in xi ((m, 6), or (K, m, 6))."""
        s = estimate_spread(xi, self.radius)
        self._finding("spread").note(k, s > self.limits.max_spread_m, s)

    def finite(self, k: int | np.ndarray, kind: str, a: np.ndarray, value_dims: int) -> None:
        """A non-finite value of `kind` (one of NONFINITE_KINDS)."""
        bad = nonfinite(a, value_dims)
        if isinstance(bad, np.ndarray) or bad:  # one finite step: nothing to note
            self._finding(f"nonfinite {kind}").note(k, bad)

    def separation(self, k: int | np.ndarray, pos: np.ndarray, uav_ids: Sequence[int] | None = None) -> None:
        """The closest pass of two UAVs: positions (or states) of one step ((n, 3)) or of many
        ((K, n, 3)); uav_ids: the formation index of each UAV given (default 0, 1, ...), for
        the reason's names."""
        if self.separation_floor_m > 0:
            self.closest.note(k, pos, self.separation_floor_m, uav_ids)

    def governor(self, k: int | np.ndarray, status: int | np.ndarray) -> None:
        """A failed governor step (uav_reference_ctrl.qp.governor_failed)."""
        if not isinstance(status, np.ndarray):  # one step: its verdict, asked once per status value
            bad = _GOVERNOR_FAILED.get(int(status))
            if bad is None:
                bad = _GOVERNOR_FAILED[int(status)] = bool(governor_failed(int(status)))
        else:
            bad = governor_failed(status)
        self._finding("governor").note(k, bad)

    def uav_step(self, k: int, state: np.ndarray, r_d: np.ndarray, xi: np.ndarray,
                 spread_xi: np.ndarray | None = None) -> None:
        """A UAV node's step: its own state (m, 12), desired position (m, 3) and estimate
        (m, 6); spread_xi (rows, 6): its estimate and those of the neighbours it hears."""
        if spread_xi is not None and self.error_armed:  # a node's every step: one kernel call when all is well
            finite, e, spread = one_uav_step(state, r_d, xi, spread_xi, self.radius)
            if finite and e <= self.limits.max_error_m and spread <= self.limits.max_spread_m:
                self._finding("error").note(k, False, e)
                self._finding("spread").note(k, False, spread)
                return
        self.finite(k, "state", state, 2)
        self.finite(k, "desired position", r_d, 2)
        self.finite(k, "estimate", xi, 2)
        self.error(k, state, r_d)
        if spread_xi is not None:
            self.spread(k, spread_xi)

    def leader_step(self, k: int, reference: Iterable[np.ndarray], status: int) -> None:
        """The virtual leader's step: its controlled reference (xi_c and rates) and governor status."""
        for a in reference:
            self.finite(k, "reference", a, 1)
        self.governor(k, status)

    @property
    def health(self) -> Health:
        """The verdict so far, one reason per check that failed."""
        reasons = []
        t = self._t
        e = self.findings.get("error")
        if e is not None and e.first is not None:
            reasons.append(f"formation error {e.worst:.2g} m > {self.limits.max_error_m:.3g} m from t = {t(e.first)} s")
        s = self.findings.get("spread")
        if s is not None and s.first is not None:
            reasons.append(f"frame estimates {s.worst:.2g} m apart > {self.limits.max_spread_m:.3g} m "
                           f"from t = {t(s.first)} s")
        for kind in NONFINITE_KINDS:
            f = self.findings.get(f"nonfinite {kind}")
            if f is not None and f.first is not None:
                reasons.append(f"non-finite {kind} at t = {t(f.first)} s")
        g = self.findings.get("governor")
        if g is not None and g.first is not None:
            steps = "step" if g.count == 1 else "steps"
            reasons.append(f"governor failed on {g.count} {steps} from t = {t(g.first)} s")
        c = self.closest
        if c.distance < self.separation_floor_m and c.step is not None:
            a, b = (uav_name(i) for i in c.pair)
            reasons.append(f"{a} and {b} {c.distance:.3g} m apart < {self.separation_floor_m:.3g} m "
                           f"(separation floor) at t = {t(c.step)} s")
        return Health(not reasons, tuple(reasons))

    def _t(self, k: int) -> str:
        return f"{round(k * self.dt, 2):g}"


def monitor_for(s: Any) -> HealthMonitor:
    """A monitor with a Scenario's bounds (limits_for), time step, formation radius and
    separation floor (scoring.separation_floor)."""
    return HealthMonitor(limits_for(s), s.dt, formation_radius(s.formation),
                         separation_floor_m=float(s.scoring.separation_floor))


# --- offline form ------------------------------------------------------------------------

def assess(s: Any, state: np.ndarray, r_d: np.ndarray, xi: np.ndarray,
           reference: Iterable[np.ndarray] = (), qp_status: np.ndarray | None = None,
           spread_of: Sequence[int] | None = None, uav_ids: Sequence[int] | None = None,
           everyone: np.ndarray | None = None) -> Health:
    """Health of a recorded run of Scenario `s`: arrays with time first, (K+1, n, 12)
    states, (K+1, n, 3) desired positions and (K+1, n, 6) estimates of the UAVs scored (all,
    or those that flew to the end), (K+1, 6) leader reference arrays, (K+1,) governor status.
    spread_of: the UAVs (indices into those arrays) whose estimates must agree (default all);
    uav_ids: the formation index of each UAV in the arrays (default 0, 1, ...). everyone: the
    (K+1, n, 12) states of every UAV, NaN where one was absent (a fault's gap): the separation
    check then covers them all, at the steps they flew, not only the UAVs scored."""
    m = monitor_for(s)
    state, r_d, xi = np.asarray(state), np.asarray(r_d), np.asarray(xi)
    reference = [np.asarray(a) for a in reference]
    agree = slice(None) if spread_of is None else list(spread_of)
    for k0 in range(0, state.shape[0], CHUNK_STEPS):
        c = slice(k0, k0 + CHUNK_STEPS)
        ks = np.arange(state.shape[0])[c]
        m.finite(ks, "state", state[c], 2)
        m.finite(ks, "desired position", r_d[c], 2)
        m.finite(ks, "estimate", xi[c], 2)
        m.error(ks, state[c, :, :3], r_d[c])
        m.spread(ks, xi[c][:, agree])
        if everyone is None:
            m.separation(ks, state[c], uav_ids)
        else:
            m.separation(ks, np.asarray(everyone)[c])
        for a in reference:
            m.finite(ks, "reference", a[c], 1)
        if qp_status is not None:
            m.governor(ks, np.asarray(qp_status)[c])
    return m.health


def merge(offline: Health, nodes: Mapping[str, Health], most: int = 3) -> Health:
    """The run's verdict from the offline one and what each node said of itself. The nodes
    that found a problem the record shows too are named; when the record shows none, their
    reasons ('node: reason') are the evidence: at most `most` spelled out, the rest counted."""
    unhealthy = sorted(name for name, h in nodes.items() if not h.healthy)
    reasons = list(offline.reasons)
    if reasons and unhealthy:
        reasons.append(f"unhealthy by their own checks too: {', '.join(unhealthy)}")
    elif unhealthy:
        from_nodes = [f"{name}: {r}" for name in unhealthy for r in nodes[name].reasons]
        reasons += from_nodes[:most]
        if len(from_nodes) > most:
            reasons.append(f"{len(from_nodes) - most} more from the nodes")
    return Health(offline.healthy and not unhealthy, tuple(reasons))


def record_fields(h: Health) -> dict[str, Any]:
    """The two fields a run record carries: healthy, and health (the reasons, '; '-joined)."""
    return {"healthy": h.healthy, "health": h.summary}
