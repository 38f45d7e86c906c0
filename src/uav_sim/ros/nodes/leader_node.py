"""Virtual-leader node: reads zeta from the UAVs linked to it, runs the reference PD and
the QP correction, publishes the controlled reference and the correction c_a.

A thin adapter around uav_sim.core.agents.LeaderAgent (which wraps VirtualLeader).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sensor_msgs.msg import JointState

from uav_msgs_py import cdr
from uav_msgs_py.topics import (
    CORRECTION_NAMES,
    LEADER_CORRECTION,
    LEADER_DESIRED,
    LEADER_NODE,
    LEADER_REFERENCE,
    XI_NAMES,
    uav_topic,
)
from uav_reference_ctrl.qp import STATUS_INACTIVE
from uav_sim.core.agents import LeaderAgent
from uav_sim.ros.nodes.mission_node import MissionNode
from uav_sim.ros.nodes.uav_node import maxdist_parser


class LeaderNode(MissionNode):
    role = "leader"

    def __init__(self, name: str = LEADER_NODE, **kwargs: Any):
        super().__init__(name, **kwargs)
        s = self.scenario
        self.agent = LeaderAgent(s.reference, s.ref_ctrl, s.vehicle.packed(), s.dt, s.steps)
        linked = [int(j) for j in np.flatnonzero(s.graph.leader_links)]
        self.zetas = np.array([np.concatenate([s.formation[j], s.formation[j]]) for j in linked])
        self.rows = np.arange(len(linked), dtype=np.int64)
        self._row = {}
        for r, j in enumerate(linked):
            topic = uav_topic(j, "maxdist")
            self._row[topic] = r
            self.input(JointState, topic, maxdist_parser())
        self.pub_desired = self.output(JointState, LEADER_DESIRED)
        self.pub_correction = self.output(JointState, LEADER_CORRECTION)
        self.pub_reference = self.output(JointState, LEADER_REFERENCE)
        self.out_desired = cdr.VectorWriter(name, XI_NAMES, (6, 6, 6))
        self.out_correction = cdr.VectorWriter(name, CORRECTION_NAMES, (7, 7, 0))  # [c_a, status], [u_r, 0]
        self.out_reference = cdr.VectorWriter(name, XI_NAMES, (6, 6, 6))
        self.last = None
        # compile/load the kernels and set OSQP up now, not in the first (timed) step
        LeaderAgent(s.reference, s.ref_ctrl, s.vehicle.packed(), s.dt, s.steps).step(1, self.zetas.copy(), self.rows)
        if self.agent.controller is not None:
            self.agent.controller.prepare()

    def compute(self, k: int, inputs: dict[str, tuple]) -> None:
        for topic, (_, (zeta,)) in inputs.items():
            self.zetas[self._row[topic]] = zeta
        self.last = out = self.agent.step(k, self.zetas, self.rows)
        self.health.leader_step(k, (out.xi_c, out.dxi_c, out.ddxi_c), out.status)  # uav_sim.core.health

    def publish_step(self, k: int) -> None:
        a, t = self.agent, k * self.dt_ns
        zero = np.zeros(6)
        if self.last is None:  # step 0
            ddxi_c, u_r, c_a, status = zero, zero, zero, STATUS_INACTIVE
        else:
            ddxi_c, u_r, c_a, status = self.last.ddxi_c, self.last.u_r, self.last.c_a, self.last.status
        self.publish(self.pub_desired, self.out_desired.encode(t, a.xi_r[k], a.dxi_r[k], a.ddxi_r[k]))
        self.publish(self.pub_correction, self.out_correction.encode(t, np.append(c_a, float(status)),
                                                                     np.append(u_r, 0.0)))
        self.publish(self.pub_reference, self.out_reference.encode(t, a.xi_c, a.dxi_c, ddxi_c))
