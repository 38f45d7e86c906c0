"""Checks every incoming mission value before it can reach the algorithms (pure numpy).

A message is dropped, and counted under one of REASONS, when it is malformed (wrong
sizes), carries a non-finite value, exceeds a physical bound (BOUNDS), comes from a
sender other than the topic's owner (header.frame_id, byte for byte), is stamped with a
step the mission cannot have reached yet, or (a consensus estimate, KinematicTrack) jumps
away from its sender's previous message and rates. What this does not do: authenticate. Anyone on the
DDS domain can publish a well-formed, plausible message under a UAV's name; only
DDS-Security (SROS2, in the docker image) stops that. See docs/security.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from operator import le

from uav_msgs_py.topics import WORLD_FRAME

REASONS = ("wrong_size", "non_finite", "out_of_bounds", "unexpected_sender", "wrong_frame", "future_step",
           "kinematic")
WORLD_BYTES = WORLD_FRAME.encode()


@dataclass(frozen=True)
class Bounds:
    """Magnitudes no real mission value reaches; beyond them a value is garbage."""

    position_m: float = 1.0e4
    velocity_m_s: float = 100.0
    acceleration_m_s2: float = 1.0e3
    angle_rad: float = 100.0  # frame angles are unwrapped; 16 turns is already absurd
    angle_rate_rad_s: float = 50.0
    angle_acc_rad_s2: float = 1.0e3
    extent_m: float = 1.0e3  # max-distance states d_max, d_min


BOUNDS = Bounds()


@cache
def _limits(b: Bounds) -> dict[str, tuple[float, ...]]:
    """Per-entry magnitude limits of each checked kind (one pass checks a message)."""
    def three(x: float) -> tuple[float, ...]:
        return (x, x, x)

    return {"vector": three(b.position_m) + three(b.angle_rad) + three(b.velocity_m_s)
            + three(b.angle_rate_rad_s) + three(b.acceleration_m_s2) + three(b.angle_acc_rad_s2),
            "extent": three(b.extent_m) * 2,
            "state": three(b.position_m) + three(b.velocity_m_s) + three(math.pi + 1e-9) + three(b.angle_rate_rad_s)}


def _reason(values: Sequence[float], limits: tuple[float, ...]) -> str | None:
    """None when every |value| is within its limit (NaN and inf never are), else why not.
    Plain Python over the few floats of a message: cheaper than numpy calls on tiny arrays."""
    if all(map(le, map(abs, values), limits)):
        return None
    return "non_finite" if not all(map(math.isfinite, values)) else "out_of_bounds"


def check_vector(xi: Sequence[float], dxi: Sequence[float], ddxi: Sequence[float],
                 b: Bounds = BOUNDS) -> str | None:
    """A frame estimate / reference (xi, xi', xi''): None when valid, else the reason."""
    if len(xi) != 6 or len(dxi) != 6 or len(ddxi) != 6:
        return "wrong_size"
    return _reason((*xi, *dxi, *ddxi), _limits(b)["vector"])


def check_extent(zeta: Sequence[float], b: Bounds = BOUNDS) -> str | None:
    """A max-distance state zeta = [d_max; d_min]."""
    if len(zeta) != 6:
        return "wrong_size"
    return _reason(zeta, _limits(b)["extent"])


def check_state(state: Sequence[float], b: Bounds = BOUNDS) -> str | None:
    """A true UAV state [p, v, (phi, theta, psi), rates]."""
    if len(state) != 12:
        return "wrong_size"
    return _reason(state, _limits(b)["state"])


def check_sender(frame_id: str | bytes, expected: str | bytes) -> str | None:
    """The sender named in a message (header.frame_id, an Odometry's child_frame_id) must be
    the owner exactly (no NUL, no trailing bytes)."""
    return None if frame_id == expected else "unexpected_sender"


def check_frame(frame_id: str | bytes) -> str | None:
    """A UAV state's pose is in the world frame (an Odometry's header.frame_id, exactly)."""
    return None if frame_id in (WORLD_FRAME, WORLD_BYTES) else "wrong_frame"


def check_step(step: int, newest_possible: int) -> str | None:
    """A message of a step beyond what the mission can have reached (clock, wall time)."""
    return "future_step" if step > newest_possible else None


def _floats(values: Sequence[float]) -> list[float]:
    """Plain floats (a numpy array's tolist is ten times quicker than converting each entry)."""
    tolist = getattr(values, "tolist", None)
    return tolist() if tolist is not None else list(map(float, values))


@dataclass(frozen=True)
class KinematicLimits:
    """How far a sender's consensus estimate can stray from its own rate between messages
    (docs/DESIGN.md, "Kinematic consistency of neighbour messages"): `accel` bounds the
    leader's |xi''| on every component (m/s^2, rad/s^2); a gap longer than `max_gap` steps
    re-seeds the check."""

    dt: float
    accel: float
    max_gap: int = 50
    abs_tol: float = 1e-9
    rel_tol: float = 1e-12  # of |xi|: the rounding of xi + dt xi'


class KinematicTrack:
    """The last accepted (step, xi, xi') of one sender, and the check of its next message.

    The position must follow from the previous message by the sender's own rate (the laws
    step xi_k = xi_{k-1} + dt xi'_k). A message of step k, g = k - k_last >= 1 steps on, is
    consistent when on every component
        |xi - xi_last - g dt xi'| <= (g - 1) dt (|xi' - xi'_last| + g dt accel) + g^2 / 2 dt^2 accel
    (+ rounding): 0 for a UAV's next step, dt^2 accel / 2 for the leader's trapezoid, and for
    lost messages the rates in between taken between the two ends'. The rate itself may
    change fast (a UAV cut off and reconnected turns at kappa times its disagreement), so it
    is not bounded. g = 0 (the same step again) must repeat the accepted message; an older
    step is checked backwards and not kept. The first message after reset(), or after a
    silence of more than max_gap steps, seeds the track. Plain Python over 6 floats."""

    __slots__ = ("limits", "step", "xi", "dxi")

    def __init__(self, limits: KinematicLimits) -> None:
        self.limits = limits
        self.reset()

    def reset(self) -> None:
        """Forget the sender (respawn, rejoin, back from a drop): its next message seeds the track."""
        self.step: int | None = None
        self.xi: list[float] = []
        self.dxi: list[float] = []

    def seed(self, step: int, xi: Sequence[float], dxi: Sequence[float]) -> None:
        """Start the track from a known estimate (step 0: everyone's is known from the scenario), so
        a forgery heard before the sender's first message cannot seed it instead."""
        self.step, self.xi, self.dxi = step, _floats(xi), _floats(dxi)

    def check(self, step: int, xi: Sequence[float], dxi: Sequence[float]) -> str | None:
        """None (and the message becomes the last one, unless older) when consistent, else "kinematic"."""
        lim = self.limits
        xs, ds = _floats(xi), _floats(dxi)
        if self.step is None or step - self.step > lim.max_gap:
            self.step, self.xi, self.dxi = step, xs, ds
            return None
        g = step - self.step
        if g == 0:
            same = all(abs(a - b) <= lim.abs_tol for a, b in zip((*xs, *ds), (*self.xi, *self.dxi), strict=True))
            return None if same else "kinematic"
        # newer: xi_k against (xi_{k-g}, xi'_k); older: the last one against (this one, xi'_last)
        (x1, d1, x0, d0), n = ((xs, ds, self.xi, self.dxi) if g > 0 else (self.xi, self.dxi, xs, ds)), abs(g)
        dt, acc = lim.dt, lim.accel
        h, fixed = n * dt, n * n / 2 * dt * dt * acc + lim.abs_tol
        for a, da, b, db in zip(x1, d1, x0, d0, strict=True):
            bound = fixed + (n - 1) * dt * (abs(da - db) + h * acc) + lim.rel_tol * abs(a)
            if not abs(a - b - h * da) <= bound:
                return "kinematic"
        if g > 0:
            self.step, self.xi, self.dxi = step, xs, ds
        return None
