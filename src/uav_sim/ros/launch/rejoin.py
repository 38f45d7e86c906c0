"""A respawned node's rejoin: the orchestrator tells the clock once the UAV's warm standby took over.

The standby is started with the mission: its endpoints are among the ones every node waits for
before the start (uav_sim.core.plan.expected_subscribers counts them), so when it takes over
(Event.TOOK_OVER) every publisher already delivers to it, and the clock may go on at once
(Command.REJOINED). What this replaced: a newcomer started after the kill, whose endpoints
had to be matched again (the killed process's subscriptions stay matched for their DDS lease,
so a worker had to count matches to tell), with a MATCH / MATCHED round over every worker
and a timeout. Pure Python: the orchestrator and the tests import it without ROS.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from uav_sim.ros.launch.protocol import Command


class Rejoins:
    """The orchestrator's rejoins: log each one and send REJOINED to the clock's worker.

    Workers are duck-typed (name, send): the launch's Worker, or a test's stand-in. `log(entry)`
    keeps what happened (the fault log)."""

    def __init__(self, log: Callable[[dict], None]):
        self.log = log

    def newcomer(self, w: Any, clock: Any) -> None:
        """The standby `w` took over its UAV: the clock goes on with it."""
        node = w.respawn_of
        self.log({"fault": "rejoin", "nodes": [node], "wall": time.time(), "worker": w.name})
        clock.send(Command.REJOINED, node)
