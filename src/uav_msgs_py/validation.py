"""Checks every incoming mission value before it can reach the algorithms (pure numpy).

A message is dropped, and counted under one of REASONS, when it is malformed (wrong
sizes), carries a non-finite value, exceeds a physical bound (BOUNDS), comes from a
sender other than the topic's owner (header.frame_id), or is stamped with a step the
mission cannot have reached yet. What this does not do: authenticate. Anyone on the
DDS domain can publish a well-formed, plausible message under a UAV's name; only
DDS-Security (SROS2, in the docker image) stops that. See docs/security.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from operator import le

REASONS = ("wrong_size", "non_finite", "out_of_bounds", "unexpected_sender", "future_step")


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


def check_sender(frame_id: str, expected: str) -> str | None:
    return None if frame_id == expected else "unexpected_sender"


def check_step(step: int, newest_possible: int) -> str | None:
    """A message of a step beyond what the mission can have reached (clock, wall time)."""
    return "future_step" if step > newest_possible else None
