"""One UAV's view of step k-1, built from its neighbours' messages (pure numpy).

A UAV node fills it from DDS messages; the delayed engine (uav_sim.engine.delayed) fills it from
its own history of what every agent published. Both use `LocalWorld.fill`, so what a
message of another step than k-1 (realtime, a delayed link) means is decided in one place.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uav_consensus.frames import rotation
from uav_msgs_py.topics import LEADER_REFERENCE
from uav_sim.config.scenario import Scenario
from uav_sim.core.agents import UavGroup
from uav_sim.core.inbox import realtime_inputs  # noqa: F401 - re-exported: the rule is a step rule now
from uav_sim.core.plan import uav_subscriptions
from uav_sim.core.vehicle import STATE_DIM, hover_state
from uav_sim.core.wiring import UavWiring

# a message more than this many steps late (a paused or starved node catching up), or newer
# than k-1, is moved to step k-1 along its rates; the others are used as they are (fill)
EXTRAPOLATE_AFTER_STEPS = 10
# a moved estimate follows its acceleration this long at most, then its rate at the end of it: the
# acceleration of an estimate is its kappa-amplified reaction to its neighbours' jitter, not a
# forecast (one of 8 m/s^2 carried over a 1.5 s pause put uav_1's estimate 9 m off and flung it
# to 1,400 m/s); the rate is what the estimate really moves at
ACCEL_HORIZON_S = 0.1


class LocalWorld:
    """World rows (self first, the agents it hears) and which input topic fills which row."""

    def __init__(self, s: Scenario, wiring: UavWiring, extrapolate_after: int | None = EXTRAPOLATE_AFTER_STEPS):
        rows = len(wiring.world)
        self.dt = s.dt
        self.extrapolate_after = extrapolate_after  # None: never; 0: always (ablations of delay_margin.py)
        self.xi = np.tile(s.reference.start, (rows, 1))
        self.dxi = np.zeros((rows, 6))
        self.ddxi = np.zeros((rows, 6))
        self.zeta = np.zeros((rows, 6))
        self.veh = np.zeros((rows, STATE_DIM))
        self.age = np.zeros(rows)  # s: how much older than step k-1 each row's state is (safety filter)
        start_pos = s.reference.start[:3] + s.formation @ rotation(s.reference.start[3:]).T
        for r, agent in enumerate(wiring.world):  # everyone's step-0 values are known
            if agent < s.n:
                self.zeta[r] = np.concatenate([s.formation[agent], s.formation[agent]])
                self.veh[r] = hover_state(start_pos[agent])
        self.row_of_topic: dict[str, tuple[int, str]] = {}
        for topic in uav_subscriptions(s, wiring.uav, lockstep=False):
            if topic == LEADER_REFERENCE:
                self.row_of_topic[topic] = (wiring.row_of(s.n), "consensus")
            else:
                agent = int(topic.split("/")[1].split("_")[1]) - 1
                self.row_of_topic[topic] = (wiring.row_of(agent), topic.rsplit("/", 1)[1])

    def fill(self, k: int, own: UavGroup, inputs: dict[str, tuple[int, Any]]) -> None:
        """Row 0 from `own`; the others from {topic: (step of the message, payload)}.

        A message up to EXTRAPOLATE_AFTER_STEPS late (realtime jitter, a slow link) is used
        as it is: the latest neighbour data (DESIGN.md section 3). Moving it to step k-1
        along its rates would feed the neighbours' rates forward with gain 1 + kappa h > 1
        in Ren's law xi_i' = mean(xi_j' - kappa (xi_i - xi_j)), and around every edge of the
        graph the rates then grow without bound: a sustained delay of one step diverges at
        every kappa from 1 to 10 (benchmarks/delay_margin.py). Two kinds of message are
        moved along their rates: an older one, which only a node catching up after a pause
        or a stall sees, and a newer one (of step k or later), which a node that lags its
        neighbours sees; both are one-off gaps, not a loop, and replaying a second of
        missed steps on frozen or future values throws the formation about (measured,
        realtime 1 s pause of uav_1: J 48-148 and 0.18 m separation as they are, J 3.8-21
        and 0.63 m moved).
        """
        self.xi[0], self.dxi[0], self.ddxi[0] = own.xi[0], own.dxi[0], own.ddxi[0]
        self.zeta[0], self.veh[0] = own.zeta[0], own.veh[0]
        for topic, (step, payload) in inputs.items():
            row, kind = self.row_of_topic[topic]
            late = k - 1 - step
            if self.extrapolate_after is not None and (late < 0 or late > self.extrapolate_after):
                payload = _along_rates(kind, payload, late * self.dt)
            if kind == "consensus":
                self.xi[row], self.dxi[row], self.ddxi[row] = payload
            elif kind == "maxdist":
                self.zeta[row] = payload[0]
            else:
                self.veh[row] = payload[0]
                self.age[row] = max(late, 0) * self.dt

    def step(self, own: UavGroup) -> None:
        own.step(self.xi, self.dxi, self.ddxi, self.zeta, self.veh, self.age)

    def rejoin(self, own: UavGroup, vehicle_state: np.ndarray) -> None:
        own.rejoin(self.xi, self.dxi, self.ddxi, self.zeta, vehicle_state)


def _along_rates(kind: str, payload: tuple, h: float) -> tuple:
    """A message moved h seconds along its own rates (what fill() does not do by default): an
    estimate with its acceleration for up to ACCEL_HORIZON_S, then at the rate that reached."""
    if kind == "consensus":
        xi, dxi, ddxi = payload
        if abs(h) <= ACCEL_HORIZON_S:
            return xi + h * dxi + 0.5 * h * h * ddxi, dxi + h * ddxi, ddxi
        ha = math.copysign(ACCEL_HORIZON_S, h)
        return xi + h * dxi + (ha * h - 0.5 * ha * ha) * ddxi, dxi + ha * ddxi, ddxi
    if kind == "state":
        veh = payload[0].copy()
        veh[0:3] += h * veh[3:6]
        return (veh,)
    return payload
