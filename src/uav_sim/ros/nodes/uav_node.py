"""UAV node `uav_<i>`: one quadrotor, its frame consensus and its max-distance consensus.

A thin adapter: it fills its local world from neighbour messages and calls
uav_sim.core.agents.UavGroup.step, the function the in-process engine uses.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from uav_msgs_py import cdr
from uav_msgs_py.topics import LEADER_REFERENCE, XI_NAMES, ZETA_NAMES, uav_name, uav_topic
from uav_msgs_py.validation import check_extent, check_frame, check_state, check_vector
from uav_sim.core.agents import UavGroup
from uav_sim.core.local_world import LocalWorld
from uav_sim.core.step_rules import kinematic_limits
from uav_sim.core.vehicle import step_vehicles_corrected
from uav_sim.core.wiring import uav_group, uav_wiring
from uav_sim.ros.nodes.mission_node import MissionNode


def consensus_parser() -> Callable[[bytes], tuple[bytes, tuple | str]]:
    """A parser for one consensus topic (its reader learns that topic's layout)."""
    read = cdr.VectorReader()

    def parse(data: bytes) -> tuple[bytes, tuple | str]:
        sender, xi, dxi, ddxi = read(data)
        return sender, check_vector(xi, dxi, ddxi) or (np.array(xi), np.array(dxi), np.array(ddxi))
    return parse


def maxdist_parser() -> Callable[[bytes], tuple[bytes, tuple | str]]:
    """A parser for one max-distance topic."""
    read = cdr.VectorReader()

    def parse(data: bytes) -> tuple[bytes, tuple | str]:
        sender, zeta, _, _ = read(data)
        return sender, check_extent(zeta) or (np.array(zeta),)
    return parse


def _parse_state(data: bytes) -> tuple[bytes, tuple | str]:
    """A neighbour's Odometry: its sender is child_frame_id, its pose must be in "world"."""
    frame, sender, s = cdr.decode_odometry(data)
    return sender, check_frame(frame) or check_state(s) or (s,)


class UavNode(MissionNode):
    role = "uav"

    def __init__(self, name: str, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.declare_parameter("uav_id", 0)
        self.declare_parameter("neighbours", [0])
        uav_id = self.get_parameter("uav_id").value
        s = self.scenario
        if not 1 <= uav_id <= s.n or uav_name(uav_id - 1) != name:
            raise ValueError(f"node {name}: uav_id {uav_id} does not name a UAV of the scenario (1..{s.n})")
        i = self.uav_index = uav_id - 1
        self.took_over: dict[str, Any] | None = None  # a standby that took over (take_over)
        declared = sorted(int(j) for j in self.get_parameter("neighbours").value if j)
        graph_nb = sorted(int(j) + 1 for j in np.flatnonzero(s.graph.adjacency[i]))
        if declared and declared != graph_nb:
            raise ValueError(f"node {name}: parameter neighbours {declared} differs from the scenario's {graph_nb}")
        self.wiring = uav_wiring(s, i)
        self.group: UavGroup = uav_group(s, self.wiring)
        self.world = LocalWorld(s, self.wiring)
        self._spread_rows = self._heard_rows()
        parsers = {"consensus": consensus_parser, "maxdist": maxdist_parser, "state": lambda: _parse_state}
        limits = kinematic_limits(s)
        for topic, (_, kind) in self.world.row_of_topic.items():
            self.input(Odometry if kind == "state" else JointState, topic, parsers[kind]())
            if kind == "consensus":  # an estimate must follow on from its sender's last one (from step 0's)
                self.rules.check_kinematics(topic, limits, self._step0_estimate(topic))
        self.pub_consensus = self.output(JointState, uav_topic(i, "consensus"))
        self.pub_maxdist = self.output(JointState, uav_topic(i, "maxdist"))
        self.pub_desired = self.output(PointStamped, uav_topic(i, "desired"))
        self.pub_state = self.output(Odometry, uav_topic(i, "state"))
        self.out_consensus = cdr.VectorWriter(name, XI_NAMES, (6, 6, 6))
        self.out_maxdist = cdr.VectorWriter(name, ZETA_NAMES, (6, 0, 0))
        self.out_desired = cdr.PointWriter(name)
        self.out_state = cdr.OdometryWriter(name)
        # compile/load every kernel now, not in the first (timed) step
        w = self.world
        warm = uav_group(s, self.wiring)
        warm.step(w.xi.copy(), w.dxi.copy(), w.ddxi.copy(), w.zeta.copy(), w.veh.copy())
        # and the steps of a drop and a return (own-rate law, fade-in), which a fault brings mid-mission
        others = set(range(1, len(self.wiring.world)))
        for change in (warm.drop, warm.restore):
            change(others)
            warm.step(w.xi.copy(), w.dxi.copy(), w.ddxi.copy(), w.zeta.copy(), w.veh.copy())
        # and the vehicle step with a safety correction, which the first close approach needs
        step_vehicles_corrected(warm.veh, warm.r_d, warm.v_d, warm.a_d, warm.p, s.dt, 1, warm.u, warm.cmd,
                                np.full((1, 3), 1e-3))

    def _step0_estimate(self, topic: str) -> tuple[np.ndarray, np.ndarray]:
        """What a consensus input says at step 0: a UAV's estimate is xi_r(0) at rest, the leader's
        reference its first sample (a restarted node hears much later steps: they re-seed the track)."""
        if topic == LEADER_REFERENCE:
            xi, dxi, _ = self.scenario.reference.sample(np.zeros(1))
            return xi[0], dxi[0]
        return self.scenario.reference.start, np.zeros(6)

    def _rows_of(self, nodes: set[str]) -> set[int]:
        rows = set()
        for name in nodes:
            agent = int(name.split("_")[1]) - 1 if name.startswith("uav_") else self.scenario.n  # n: the VL
            if agent in self.wiring.world:
                rows.add(self.wiring.row_of(agent))
        return rows

    def _heard_rows(self) -> np.ndarray:
        """World rows of itself and the UAV neighbours in its consensus (not those dropped):
        the estimates its health check compares."""
        c, vl = self.group.ccsr, self.scenario.n
        heard = [int(j) for j, w in zip(c.idx, self.group.weights, strict=True)
                 if w > 0.0 and self.wiring.world[int(j)] != vl]
        return np.array([0, *heard], dtype=np.int64)

    def on_sources_dropped(self, nodes: set[str]) -> None:
        self.group.drop(self._rows_of(nodes))
        self._spread_rows = self._heard_rows()

    def on_sources_restored(self, nodes: set[str]) -> None:
        self.group.restore(self._rows_of(nodes))
        self._spread_rows = self._heard_rows()

    def report(self) -> dict[str, Any]:
        out = super().report()
        out["isolated_steps"] = int(self.group.isolated_steps.max())
        out["safety_active_steps"] = 0 if self.group.safety is None else self.group.safety.active_steps
        if self.took_over is not None:  # a standby that took over: when, and from which state
            out["took_over"] = dict(self.took_over, rejoined_wall=self.rules.rejoined_wall)
            if self.rules.t0_wall is not None and self.rules.rejoined_wall is not None:
                # realtime: from the wall time its UAV's kill step was due (it cannot have died sooner)
                due = self.rules.t0_wall + (self.took_over["state_step"] + 1) * self.scenario.dt
                out["took_over"]["back_after_kill_s"] = self.rules.rejoined_wall - due
        return out

    # --- a respawn's warm standby (ros.nodes.standby) ---------------------------------------
    def stand_by(self) -> None:
        """Be this UAV's warm standby: hear every input and the UAV's own state from now on, step
        nothing, and take over from the UAV's last state once it is killed (take_over)."""
        from uav_sim.core.held_inputs import HeldInputs
        from uav_sim.ros.nodes.standby import Shadow
        from uav_sim.ros.transport.intra_process import raw_subscription
        from uav_sim.ros.transport.qos_profiles import profile_for

        self.rules.standby = True
        self.held = HeldInputs(self.rules.lockstep, self.rules.rejoin_at[self.get_name()])
        topic = uav_topic(self.uav_index, "state")
        self.shadow = Shadow(self.get_name(), self.dt_ns, self.rules.newest_possible_step)
        self._mission_subs.append(raw_subscription(self, Odometry, topic, self.shadow, profile_for(topic, self.steps)))

    def take_over(self, state: np.ndarray, step: int) -> None:
        """The UAV was killed: from here on this node is it, restarted from its state of `step`, with
        the inputs it kept while standing by handed to its rules first (as if heard now)."""
        held, self.held = self.held, None
        self.took_over = {"state_step": int(step), "wall": time.time(), "heard_standing_by": held.seen}
        for topic, data in held.drain():
            self._handle_input(topic, data)
        self.rules.take_over(np.asarray(state, dtype=float))

    def compute(self, k: int, inputs: dict[str, tuple]) -> None:
        w, g = self.world, self.group
        w.fill(k, g, inputs)
        w.step(g)
        # its own step k, and the spread of step k-1's estimates it heard (its own included)
        self.health.uav_step(k, g.veh, g.r_d, g.xi, w.xi[self._spread_rows])

    def rejoin(self, k: int, inputs: dict[str, tuple]) -> None:
        """Restarted, or resumed far behind after a pause (realtime): step k's estimate and
        extent from the neighbours, the vehicle from its last state (the one the recorder held
        for a respawn, its own for a pause; UavGroup.rejoin). It resumes where it was last
        seen, so its error check waits until it has caught up (HealthMonitor.catching_up)."""
        vehicle = self.rejoin_state if self.rejoin_state is not None else self.group.veh.copy()
        self.world.fill(k, self.group, inputs)
        self.world.rejoin(self.group, vehicle)
        self.health.catching_up()

    def publish_step(self, k: int) -> None:
        g = self.group
        t = k * self.dt_ns
        self.publish(self.pub_consensus, self.out_consensus.encode(t, g.xi[0], g.dxi[0], g.ddxi[0]))
        self.publish(self.pub_maxdist, self.out_maxdist.encode(t, g.zeta[0]))
        self.publish(self.pub_desired, self.out_desired.encode(t, g.r_d[0]))
        self.publish(self.pub_state, self.out_state.encode(t, g.veh[0]))  # last: the clock waits on it
