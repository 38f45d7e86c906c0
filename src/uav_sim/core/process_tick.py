"""One realtime timer tick of a process's mission nodes (pure: no ROS).

A process with several nodes ticks them all from one timer: the wall clock's due step is read
once, and a late tick runs its missed steps one at a time for every node, so no node computes
a step on values its neighbours have already moved past (core.step_rules.StepRules.tick).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from typing import Any

from uav_sim.core.step_rules import StepRules

__all__ = ["tick_all", "tick_steps"]


def tick_steps(rules: Sequence[StepRules], due: int) -> range:
    """The steps one process tick at wall-clock step `due` runs: from the step after the least
    advanced node that is still stepping (not done, not waiting to rejoin, no standby), through due."""
    first = min((r.k for r in rules if not r.done and r.rejoin_state is None and not r.standby), default=due) + 1
    return range(min(first, due), due + 1)


def tick_all(rules: Sequence[StepRules], due: int,
             hold: Callable[[], AbstractContextManager[Any]] = nullcontext) -> None:
    """One realtime timer tick of a process's nodes, the wall clock at step `due` (read once
    for the whole tick: a node late in the tick steps with the others).

    A late tick runs the missed steps one at a time, every node each step, so step s uses
    the neighbours' step s-1 values as a tick on time does (not each node all of its missed
    steps on values frozen at the tick's start). Each node's step runs inside hold() (the
    ROS node's intra-process hand-over of its messages once its step is done)."""
    for step in tick_steps(rules, due):
        for r in rules:
            with hold():
                r.tick(step, due)
