"""Desired reference trajectory xi_r(t) driven by piecewise-constant xi_r''.

Integrated in closed form, so xi_r, xi_r' and xi_r'' are exact at any t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AccelSegment:
    t_from: float
    t_to: float
    accel: np.ndarray  # (6,)


class ReferenceTrajectory:
    """xi_r(t) from a start pose at rest and segments of constant acceleration.

    Overlapping segments add up.
    """

    def __init__(self, start: np.ndarray, segments: list[AccelSegment]):
        self.start = np.asarray(start, dtype=float)
        self.segments = list(segments)

    def accel(self, t: float) -> np.ndarray:
        a = np.zeros(6)
        for s in self.segments:
            if s.t_from <= t < s.t_to:
                a += s.accel
        return a

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(xi_r, xi_r', xi_r'') at times t (shape (K,) -> (K, 6) each; scalar -> (6,))."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        pos = np.tile(self.start, (tt.size, 1))
        vel = np.zeros((tt.size, 6))
        acc = np.zeros((tt.size, 6))
        for s in self.segments:
            tau = np.clip(tt - s.t_from, 0.0, s.t_to - s.t_from)  # time spent in the segment
            after = tt - s.t_from - tau  # time since the segment ended (0 while inside)
            active = (tt >= s.t_from) & (tt < s.t_to)
            vel += np.outer(tau, s.accel)
            pos += np.outer(0.5 * tau**2 + tau * after, s.accel)
            acc += np.outer(active.astype(float), s.accel)
        if np.ndim(t) == 0:
            return pos[0], vel[0], acc[0]
        return pos, vel, acc

    def first_rotation_onset(self) -> float | None:
        """Start of the first segment that accelerates an Euler angle (the disturbance t_d)."""
        starts = [s.t_from for s in self.segments if np.any(s.accel[3:] != 0.0)]
        return min(starts) if starts else None
