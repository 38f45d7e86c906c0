"""Formation view: a visualization_msgs/MarkerArray of the formation every MARKER_EVERY steps.

An observer (the clock does not wait for it): it reads every UAV's state and desired
position and the leader's reference, and publishes /formation/markers in the `world`
frame once it holds all of them for a step, so a recorded bag shows the formation in
Foxglove's 3-D panel. It runs in the recorder's process and reads the recorder's stream
(RecorderNode.taps) instead of subscribing itself: 2N + 1 fewer deliveries a step, of
messages it needs only every MARKER_EVERY-th of.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from uav_msgs_py import cdr, convert
from uav_msgs_py.markers import FormationMarkersWriter
from uav_msgs_py.topics import (
    LEADER_REFERENCE,
    MARKER_EVERY,
    MARKERS,
    VIEW_NODE,
    WORLD_FRAME,
    ros_name,
    uav_name,
    uav_topic,
)
from uav_sim.analysis.metrics import adjacent_pairs
from uav_sim.analysis.view_steps import StepAssembler
from uav_sim.core.plan import expected_subscribers, mission_plan
from uav_sim.ros.nodes.node_params import mission_parameters
from uav_sim.ros.transport.intra_process import raw_publisher
from uav_sim.ros.transport.qos_profiles import profile_for


class FormationViewNode(Node):
    role = "view"

    def __init__(self, name: str = VIEW_NODE, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.scenario, self.mode, _ = mission_parameters(self)
        s = self.scenario
        self.dt_ns = convert.dt_ns(s.dt)
        self.writer = FormationMarkersWriter(s.n, adjacent_pairs(s.formation), WORLD_FRAME,
                                             axis_length=float(max(0.5, np.abs(s.formation).max())))
        self.pub = raw_publisher(self, MarkerArray, MARKERS, profile_for(MARKERS, s.steps))
        self._expected = expected_subscribers(mission_plan(s, self.mode)).get(MARKERS, 0)
        #: topic -> handler of its serialized messages (the recorder calls them: attach_to)
        self.handlers: dict[str, Callable[[bytes], None]] = {}
        keys = []
        for i in range(s.n):
            keys += [self._listen(uav_topic(i, "state"), ("pos", i), lambda d: np.array(cdr.odometry_pose(d)[:3])),
                     self._listen(uav_topic(i, "desired"), ("des", i), lambda d: cdr.decode_point(d)[1])]
        keys.append(self._listen(LEADER_REFERENCE, ("ref", 0), lambda d: cdr.decode_vector(d)[1]))
        from uav_sim.ros.nodes.mission_node import STALE_STEPS

        # realtime has no clock to drop a dead UAV: one silent for STALE_STEPS is drawn where it was
        self.steps = StepAssembler(keys, MARKER_EVERY, STALE_STEPS if self.mode == "realtime" else None)
        self.sent = 0
        if self.mode == "lockstep":
            from std_msgs.msg import String

            from uav_msgs_py.topics import DROPPED

            self.create_subscription(String, ros_name(DROPPED), self._on_dropped, profile_for(DROPPED))

    def _on_dropped(self, msg: Any) -> None:
        from uav_sim.ros.nodes.mission_node import parse_dropped

        _, nodes = parse_dropped(msg)
        gone = [key for i in range(self.scenario.n) if uav_name(i) in nodes for key in (("pos", i), ("des", i))]
        self._publish(self.steps.drop(gone))

    def attach_to(self, recorder: Any) -> None:
        """Read the messages `recorder` records (both nodes live in one process)."""
        for topic, handler in self.handlers.items():
            recorder.taps[topic] = handler

    def _listen(self, topic: str, key: tuple, parse: Callable[[bytes], Any]) -> tuple:
        def callback(data: bytes) -> None:  # serialized: most steps need only the stamp
            try:
                k = cdr.stamp_ns(data) // self.dt_ns
                if k % MARKER_EVERY:
                    return
                value = parse(data)
            except cdr.CdrError:
                return  # malformed: the step is drawn from the last good value
            self._publish(self.steps.add(key, k, value))
        self.handlers[topic] = callback
        return key

    def _publish(self, whole: list[tuple[int, dict]]) -> None:
        n = self.scenario.n
        for k, got in whole:
            pos = np.array([got[("pos", i)] for i in range(n)])
            des = np.array([got[("des", i)] for i in range(n)])
            self.pub.publish(self.writer.encode(k * self.dt_ns, pos, des, got[("ref", 0)]))
            self.sent += 1

    def matched(self) -> bool:
        return self.pub.get_subscription_count() >= self._expected

    def report(self) -> dict[str, Any]:
        return {"node": self.get_name(), "role": self.role, "sent": {MARKERS: self.sent}}
