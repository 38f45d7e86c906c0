"""A respawn's warm standby of a UAV node: the newest true state of the UAV it stands in for.

The standby is a second UavNode of the same UAV, made with the mission: its process, its node,
its subscriptions and its (silent) publishers exist and have matched before the mission starts,
so when the UAV is killed nothing is left to start but the rejoin. What it needs from the
killed UAV is the state that UAV was last in, which the UAV published on its own state topic:
Shadow keeps the newest valid one of them (the sender, the size, the bounds and the step are
checked, as every input is).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uav_msgs_py import cdr
from uav_msgs_py.topics import WORLD_FRAME
from uav_msgs_py.validation import check_state

_WORLD = WORLD_FRAME.encode()


class Shadow:
    """The newest valid state message of `owner` on its state topic (fed by a subscription)."""

    def __init__(self, owner: str, dt_ns: int, newest_possible: Any):
        self.owner_id, self.dt_ns, self.newest_possible = owner.encode(), dt_ns, newest_possible
        self.step: int | None = None
        self.state: np.ndarray | None = None
        self.rejected = 0

    def __call__(self, data: bytes) -> None:
        try:
            k = cdr.stamp_ns(data) // self.dt_ns
            frame, sender, state = cdr.decode_odometry(data)
        except cdr.CdrError:
            self.rejected += 1
            return
        mine = frame == _WORLD and sender == self.owner_id
        if not mine or check_state(state) is not None or not 0 <= k <= self.newest_possible():
            self.rejected += 1
            return
        if self.step is None or k > self.step:
            self.step, self.state = k, np.array(state, dtype=float)

    def newest(self) -> tuple[int, np.ndarray] | None:
        """(step, state) of the newest valid state heard, or None."""
        return None if self.step is None else (self.step, self.state)
