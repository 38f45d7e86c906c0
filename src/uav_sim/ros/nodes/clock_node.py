"""Lockstep clock: publishes /clock = k dt, and k+1 only once every node has published step k.

It watches each UAV's state topic and the leader's reference (the last message each
node publishes in a step), so the mission runs as fast as the slowest node allows and
is deterministic. A node that sends nothing for a step within `node_timeout_s` of wall
time (killed, hung) is dropped: the clock says so in its log, on /_clock/dropped (so the
other nodes stop waiting for it) and in its report, and the mission goes on without it.
It also stays within RECORDER_LAG_STEPS of the recorder's progress:
a recorder that falls behind (a slow disk, lossy UDP links) slows the mission down
instead of losing samples that dropped out of the publishers' reliable history.
"""

from __future__ import annotations

import json
import time
from collections import defaultdict
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from uav_msgs_py import cdr, convert
from uav_msgs_py.topics import (
    CLOCK,
    CLOCK_NODE,
    DROPPED,
    LEADER_REFERENCE,
    RECORDER_LAG_STEPS,
    RECORDER_PROGRESS,
    expected_sender,
    ros_name,
    uav_topic,
)
from uav_sim.core.plan import expected_subscribers, mission_plan
from uav_sim.ros.nodes.node_params import mission_parameters, rejoin_schedule
from uav_sim.ros.transport.intra_process import raw_publisher, raw_subscription
from uav_sim.ros.transport.qos_profiles import profile_for


class ClockNode(Node):
    role = "clock"

    def __init__(self, name: str = CLOCK_NODE, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.scenario, _, _ = mission_parameters(self)
        self.steps = self.scenario.steps
        self.dt_ns = convert.dt_ns(self.scenario.dt)
        self.pub = raw_publisher(self, Clock, CLOCK, profile_for(CLOCK, self.steps))
        watched = [uav_topic(i, "state") for i in range(self.scenario.n)] + [LEADER_REFERENCE]
        self.n_watched = len(watched)
        self.active = set(watched)  # the topics a step still waits for
        self.declare_parameter("node_timeout_s", 2.0)
        self.node_timeout_s = float(self.get_parameter("node_timeout_s").value)
        self.dropped: dict[str, int] = {}  # node -> the step it failed to send
        # --respawn: node -> the step its restarted process publishes first. The clock holds
        # before step-1 until the orchestrator says the new process is up (ready_rejoiners),
        # so the newcomer hears its neighbours' messages of step-1, and waits for it from then on.
        self.rejoin_at = rejoin_schedule(self)
        self._expected = expected_subscribers(mission_plan(self.scenario, "lockstep"), standbys=self.rejoin_at)[CLOCK]
        self.ready_rejoiners: set[str] = set()
        self.rejoined: dict[str, int] = {}
        from std_msgs.msg import String

        self._String = String
        self.pub_dropped = self.create_publisher(String, ros_name(DROPPED), profile_for(DROPPED))
        self._last_progress = time.monotonic()
        self.create_timer(0.25, self._watchdog)
        self._seen: dict[int, set[str]] = defaultdict(set)
        self._sender_id = {t: expected_sender(t).encode() for t in watched}  # as cdr.sender reads it
        self._is_state = {t: t.endswith("/state") for t in watched}  # an Odometry: its sender in child_frame_id
        self._watch_subs = []
        for topic in watched:
            msg_type = Odometry if topic.endswith("/state") else JointState
            self._watch_subs.append(raw_subscription(  # raw: only the stamp is read
                self, msg_type, topic, lambda data, t=topic: self._on_step(t, data), profile_for(topic, self.steps)))
        self.recorded_k = -1
        self._progress_sub = raw_subscription(self, Clock, RECORDER_PROGRESS, self._on_progress,
                                              profile_for(RECORDER_PROGRESS, self.steps))
        self.k = -1
        self.done = False
        self.started = False
        self.t_first = self.t_last = None
        self.sent = 0

    def matched(self) -> bool:
        return self.pub.get_subscription_count() >= self._expected and all(
            s.get_publisher_count() >= 1 for s in (*self._watch_subs, self._progress_sub))

    def start(self) -> None:
        self.started = True
        self.t_first = time.monotonic()
        self._tick(0)

    def _tick(self, k: int) -> None:
        for node, step in self.rejoin_at.items():
            if step == k and node in self.dropped:  # its state of step k is awaited again
                self.active.add(uav_topic(int(node.split("_")[1]) - 1, "state"))
                self.rejoined[node] = k
                self.get_logger().warning(f"{node} restarted: it rejoins at step {k}")
        self.k = k
        self._last_progress = time.monotonic()
        self.pub.publish(cdr.encode_clock(k * self.dt_ns))
        self.sent += 1

    def _on_step(self, topic: str, data: bytes) -> None:
        """A watched topic's message of step k: its owner has published k. Only the owner's
        name, and only the steps still to come, so a second publisher's stamps (a flood of
        them) neither fill _seen nor stand in for a step that is over."""
        try:
            k = cdr.stamp_ns(data) // self.dt_ns
            if not self.k <= k <= self.steps or cdr.sender(data, self._is_state[topic]) != self._sender_id[topic]:
                return
        except cdr.CdrError:
            return  # malformed: the owner's next valid message counts
        self._seen[k].add(topic)
        self._advance()

    def _on_progress(self, data: bytes) -> None:
        try:
            t_ns = cdr.stamp_ns(data)
        except cdr.CdrError:
            return  # not the recorder's (its progress is trusted: a hidden topic of the graph)
        self.recorded_k = max(self.recorded_k, t_ns // self.dt_ns)
        self._advance()

    def _watchdog(self) -> None:
        """Drop the nodes that sent nothing for the current step within node_timeout_s."""
        if not self.started or self.done or time.monotonic() - self._last_progress < self.node_timeout_s:
            return
        if self.k + 1 - self.recorded_k > RECORDER_LAG_STEPS and self.active <= self._seen.get(self.k, set()):
            return  # waiting for the recorder, not for a node
        missing = self.active - self._seen.get(self.k, set())
        if missing:
            self._drop(missing, f"sent nothing for step {self.k} in {self.node_timeout_s:.1f} s")

    def lost(self, nodes: set[str]) -> None:
        """The orchestrator saw these nodes' process die (a kill): drop them at once, at the step the
        clock is at, instead of after node_timeout_s. Why: a neighbour that waits for a message the
        dead process never sent is silent too, and a timeout drops it with the dead one (seen in 1
        of 50 kill-and-respawn runs: uav_3 and uav_5 dropped with the killed uav_4, and the
        newcomer then had no neighbour to rejoin from)."""
        gone = {t for t in self.active if expected_sender(t) in nodes and expected_sender(t) not in self.dropped}
        if gone and self.started and not self.done:
            self._drop(gone, "died with its process")

    def _drop(self, missing: set[str], why: str) -> None:
        for topic in sorted(missing):
            node = expected_sender(topic)
            self.dropped[node] = self.k
            self.get_logger().error(f"{node} {why}: dropped at step {self.k} from the mission, which goes on "
                                    "without it")
        self.active -= missing
        # the nodes out now: not one a respawn brought back (its neighbours would drop it again)
        out = sorted(set(self.dropped) - {expected_sender(t) for t in self.active})
        self.pub_dropped.publish(self._String(data=json.dumps({"k": self.k, "nodes": out})))
        self._last_progress = time.monotonic()
        self._advance()

    def _advance(self) -> None:
        while self.started and not self.done and self.active <= self._seen.get(self.k, set()):
            if self.k >= self.steps:
                self._seen.pop(self.k, None)  # none seen: every node was dropped
                self.done = True
                self.t_last = time.monotonic()
                return
            if self.k + 1 - self.recorded_k > RECORDER_LAG_STEPS:
                return  # the recorder's next progress message resumes the stepping
            if self._waiting_for_rejoin(self.k + 1):
                return  # rejoin_ready() resumes it
            self._seen.pop(self.k, None)
            self._tick(self.k + 1)

    def _waiting_for_rejoin(self, k: int) -> bool:
        return any(step - 1 == k and node in self.dropped and node not in self.ready_rejoiners
                   for node, step in self.rejoin_at.items())

    def rejoin_ready(self, node: str) -> None:
        """The restarted process of `node` is up and matched: let the mission go on."""
        if node not in self.ready_rejoiners:
            self.ready_rejoiners.add(node)
            self._last_progress = time.monotonic()
            self._advance()

    def report(self) -> dict[str, Any]:
        wall = (self.t_last - self.t_first) if self.t_last and self.t_first else None
        return {"node": self.get_name(), "role": self.role, "steps": self.k, "sent": {CLOCK: self.sent},
                "stepping_wall_s": wall, "dropped": dict(self.dropped), "rejoined": dict(self.rejoined)}
