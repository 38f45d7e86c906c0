"""Checks every incoming mission value before it can reach the algorithms (pure numpy).

A message is dropped, and counted under one of REASONS, when it is malformed (wrong
sizes), carries a non-finite value, exceeds a physical bound (BOUNDS), comes from a
sender other than the topic's owner (header.frame_id), or is stamped with a step the
mission cannot have reached yet. What this does not do: authenticate. Anyone on the
DDS domain can publish a well-formed, plausible message under a UAV's name; only
DDS-Security (SROS2, in the docker image) stops that. See the README's security notes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


def _within(values: np.ndarray, limit: float) -> bool:
    return bool(np.all(np.abs(values) <= limit))


def check_vector(xi: np.ndarray, dxi: np.ndarray, ddxi: np.ndarray, b: Bounds = BOUNDS) -> str | None:
    """A frame estimate / reference (xi, xi', xi''): None when valid, else the reason."""
    if xi.size != 6 or dxi.size != 6 or ddxi.size != 6:
        return "wrong_size"
    if not (np.isfinite(xi).all() and np.isfinite(dxi).all() and np.isfinite(ddxi).all()):
        return "non_finite"
    ok = (_within(xi[:3], b.position_m) and _within(xi[3:], b.angle_rad)
          and _within(dxi[:3], b.velocity_m_s) and _within(dxi[3:], b.angle_rate_rad_s)
          and _within(ddxi[:3], b.acceleration_m_s2) and _within(ddxi[3:], b.angle_acc_rad_s2))
    return None if ok else "out_of_bounds"


def check_extent(zeta: np.ndarray, b: Bounds = BOUNDS) -> str | None:
    """A max-distance state zeta = [d_max; d_min]."""
    if zeta.size != 6:
        return "wrong_size"
    if not np.isfinite(zeta).all():
        return "non_finite"
    return None if _within(zeta, b.extent_m) else "out_of_bounds"


def check_state(state: np.ndarray, b: Bounds = BOUNDS) -> str | None:
    """A true UAV state [p, v, (phi, theta, psi), rates]."""
    if state.size != 12:
        return "wrong_size"
    if not np.isfinite(state).all():
        return "non_finite"
    ok = (_within(state[0:3], b.position_m) and _within(state[3:6], b.velocity_m_s)
          and _within(state[6:9], np.pi + 1e-9) and _within(state[9:12], b.angle_rate_rad_s))
    return None if ok else "out_of_bounds"


def check_sender(frame_id: str, expected: str) -> str | None:
    return None if frame_id == expected else "unexpected_sender"


def check_step(step: int, newest_possible: int) -> str | None:
    """A message of a step beyond what the mission can have reached (clock, wall time)."""
    return "future_step" if step > newest_possible else None
