"""The bound of the kinematic check on a scenario's consensus messages (docs/DESIGN.md,
"Kinematic consistency of neighbour messages"): how far a sender's estimate may move from
its last one, derived from the dynamics the scenario allows."""

from __future__ import annotations

import numpy as np

from uav_msgs_py.validation import KinematicLimits
from uav_sim.config.scenario import Scenario
from uav_sim.core.inbox import STALE_STEPS

KINEMATIC_MARGIN = 2.0  # the bound's factor over the fastest the leader can move (docs/DESIGN.md)


def kinematic_limits(s: Scenario) -> KinematicLimits:
    """The kinematic check of a scenario's consensus messages: the leader's |xi''| is bounded
    by KINEMATIC_MARGIN times the larger of the vehicle's acceleration authority (what the
    leader's QP keeps its reference within) and the uncorrected reference's own peak (the
    no_ref variant flies it as it is); docs/DESIGN.md derives it."""
    v = s.vehicle
    authority = max(v.gravity * float(np.tan(max(v.tilt_max))), v.f_max / v.mass - v.gravity, v.gravity)
    _, _, ddxi_r = s.reference.sample(np.arange(s.steps + 1) * s.dt)
    return KinematicLimits(dt=s.dt, accel=KINEMATIC_MARGIN * max(authority, float(np.abs(ddxi_r).max())),
                           max_gap=STALE_STEPS)
