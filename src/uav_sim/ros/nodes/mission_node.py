"""Shared machinery of the mission nodes: parameters, endpoints and timers around the step rules.

A node declares ROS parameters `scenario_file` (the resolved scenario YAML the
orchestrator writes) and `mode` (lockstep | realtime). Everything else, identity and
wiring included, follows from the scenario.

What a node does with its inputs, and when it computes and publishes a step, is decided
in uav_sim.core.step_rules (pure, unit-tested without ROS): lockstep, step k once /clock
has reached k*dt and the node holds every input's message of step k-1; realtime, a
wall-clock timer at 1/dt steps with the latest values. This module owns the publishers,
the subscriptions and the timers, decodes what arrives and hands it to the rules.
"""

from __future__ import annotations

import contextlib
import time
from collections import defaultdict
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from uav_msgs_py import cdr, convert, odometry_frames
from uav_msgs_py.topics import (
    CLOCK,
    DIAGNOSTICS,
    DROPPED,
    diagnostics_phase,
    diagnostics_step,
    expected_sender,
    ros_name,
)
from uav_msgs_py.validation import check_sender
from uav_sim.analysis.latency import StepLog
from uav_sim.core.health import monitor_for, warm_up
from uav_sim.core.plan import expected_subscribers, mission_plan
from uav_sim.core.process_tick import tick_all
from uav_sim.core.step_rules import STALE_STEPS, DelayLine, StepRules
from uav_sim.ros.nodes import node_log
from uav_sim.ros.nodes.node_params import mission_parameters, rejoin_schedule
from uav_sim.ros.transport import intra_process
from uav_sim.ros.transport.intra_process import batched, held, raw_publisher, raw_subscription
from uav_sim.ros.transport.qos_profiles import profile_for

__all__ = ["STALE_STEPS", "InputFanout", "MissionNode", "decode_input", "parse_dropped", "tick_process"]

# serialized message -> (sender, payload or the reason it is invalid); raises cdr.CdrError
Parser = Callable[[bytes], tuple[bytes, tuple | str]]


def parse_dropped(msg: Any) -> tuple[int, set[str]]:
    """The clock's DROPPED notice: (step, the nodes it gave up on)."""
    import json

    doc = json.loads(msg.data)
    return int(doc["k"]), set(doc["nodes"])


DIAGNOSTIC_OK, DIAGNOSTIC_WARN = ord(DiagnosticStatus.OK), ord(DiagnosticStatus.WARN)  # byte constants


class InputFanout:
    """The mission nodes of this process that read a topic and parse it alike: the bus hands
    each message to this one reader, which decodes it and checks what does not depend on
    the reader (sender, payload) once, and gives it to every node (MissionNode._accept).
    Payload arrays are shared: nodes copy them and never write to them."""

    __slots__ = ("topic", "parse", "sender_id", "dt_ns", "nodes")

    def __init__(self, topic: str, parse: Parser, sender_id: bytes, dt_ns: int):
        self.topic, self.parse, self.sender_id, self.dt_ns = topic, parse, sender_id, dt_ns
        self.nodes: list[MissionNode] = []

    def __call__(self, data: bytes) -> None:
        verdict = decode_input(data, self.parse, self.sender_id, self.dt_ns)
        now_ns = time.time_ns()  # handed to every node at once: one arrival time
        topic = self.topic
        for node in self.nodes:
            node._accept(topic, verdict, now_ns)


def decode_input(data: bytes, parse: Parser, sender_id: bytes, dt_ns: int) -> tuple[int, Any, str | None]:
    """(step, payload, reason to reject it or None) of a serialized input, before the step check.
    A step before 0 is no mission's ("before_start", as read_bag names it): it would sit in the
    inbox for ever, a key for each absurd stamp."""
    try:
        step = cdr.stamp_ns(data) // dt_ns
        sender, payload = parse(data)
    except cdr.CdrError:
        return -1, None, "wrong_size"  # truncated or malformed bytes
    reason = check_sender(sender, sender_id) or (payload if isinstance(payload, str) else None)
    return step, payload, reason or ("before_start" if step < 0 else None)


class MissionNode(Node):
    """Base class: subclasses declare inputs and outputs, and implement compute(k) and publish_step(k).
    `rules` (core.step_rules.StepRules) holds the step state and calls them back."""

    role = "node"

    def __init__(self, name: str, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.scenario, self.mode, _ = mission_parameters(self)
        self.steps = self.scenario.steps
        self.dt_ns = convert.dt_ns(self.scenario.dt)
        self.sent: dict[str, int] = defaultdict(int)
        self.extra_publishers: dict[str, int] = {}  # input topic -> publishers beyond its owner
        self._parsers: dict[str, Parser] = {}
        self._sender_ids: dict[str, bytes] = {}  # the expected sender of each input, as header.frame_id bytes
        self._input_subs: dict[str, Any] = {}
        self.held: Any = None  # a respawn's standby: its inputs, kept serialized (UavNode.stand_by)
        self._mission_pubs: dict = {}  # publisher -> its topic (rclpy's topic_name asks rcl every time)
        self._mission_subs: list = []
        # realtime: per topic and step, microseconds after the step was due (t0 + k dt) at
        # which this node published it / an input's callback ran. An input's value is the
        # message's age; paired with its publisher's log after the run, its latency
        self.published_us = StepLog(self.steps)
        self.received_us = StepLog(self.steps)
        # --respawn: node -> the step it publishes again; a restarted node gets its last true
        # state (rejoin_state, the worker sets it) and takes the rest from its neighbours (rejoin)
        rejoin_at = rejoin_schedule(self)
        self.health = monitor_for(self.scenario)  # uav_sim.core.health checks the subclasses feed every step
        warm_up()  # its kernels compiled or loaded now, not in the first (timed) step
        odometry_frames.warm_up()  # the state's encode and decode too: 9 processes compiling them at
        # step 0 of a first run after an install took more than the clock's 2 s node timeout
        # --delay: no kernel delay queue on this machine, so it is emulated here, on receipt
        self.declare_parameter("receive_delay_ms", 0.0)
        self.receive_delay_s = float(self.get_parameter("receive_delay_ms").value) / 1000.0
        self.delay = DelayLine(self.receive_delay_s, self._handle_input)
        self.rules = StepRules(self, name, mode=self.mode, steps=self.steps, dt=self.scenario.dt, dt_ns=self.dt_ns,
                               received_log=self.received_us, rejoin_at=rejoin_at, delay=self.delay)
        self._expected_subs = expected_subscribers(mission_plan(self.scenario, self.mode), standbys=rejoin_at)
        self._accept = self.rules.accept  # what InputFanout calls: straight into the rules, no frame between
        # realtime: a UAV resumed far behind could rejoin instead of replaying (StepRules._rejoin_if_behind;
        # the recorder and the scorer take its gap, records.gaps). Off: with one process per node on two
        # cores, starved processes froze past the threshold too, and the fault table got worse (faults.md)
        self.rules.pause_rejoin = False
        if self.receive_delay_s > 0:
            self.create_timer(0.002, self.delay.release)
        if self.mode == "lockstep":
            self._mission_subs.append(raw_subscription(self, Clock, CLOCK, self._on_clock,
                                                       profile_for(CLOCK, self.steps)))
            self.create_subscription(String, ros_name(DROPPED), self._on_dropped, profile_for(DROPPED))
        from diagnostic_msgs.msg import DiagnosticArray

        self.pub_diagnostics = self.output(DiagnosticArray, DIAGNOSTICS)
        self._diagnostics_phase = diagnostics_phase(name)

    # --- what the worker sets and reads (kept in the rules) ---------------------------------
    @property
    def k(self) -> int:
        """The last step published."""
        return self.rules.k

    @property
    def done(self) -> bool:
        return self.rules.done

    @property
    def kill_at_step(self) -> int | None:
        """Fault injection: SIGKILL before computing this step."""
        return self.rules.faults.kill_at_step

    @kill_at_step.setter
    def kill_at_step(self, step: int | None) -> None:
        self.rules.faults.kill_at_step = step

    @property
    def pause_at(self) -> tuple[int, float, Callable[[float], None]] | None:
        """Fault injection: (step, seconds, pause) calls pause(seconds) once, before that step."""
        return self.rules.faults.pause_at

    @pause_at.setter
    def pause_at(self, value: tuple[int, float, Callable[[float], None]] | None) -> None:
        self.rules.faults.pause_at = value

    @property
    def rejoin_state(self) -> np.ndarray | None:
        """A restarted node's last true state (the worker sets it); None once it has rejoined."""
        return self.rules.rejoin_state

    @rejoin_state.setter
    def rejoin_state(self, state: np.ndarray | None) -> None:
        self.rules.rejoin_state = state

    # --- endpoints --------------------------------------------------------------------------
    def output(self, msg_type: type, topic: str) -> Publisher:
        pub = raw_publisher(self, msg_type, topic, profile_for(topic, self.steps))
        self._mission_pubs[pub] = topic
        return pub

    def publish(self, pub: Publisher, msg: Any) -> None:
        topic = self._mission_pubs[pub]
        rules = self.rules
        if rules.t0_wall is not None and topic != DIAGNOSTICS:
            self.published_us.mark(topic, rules.publishing_step, rules.us_after_due(rules.publishing_step))
        pub.publish(msg)
        self.sent[topic] += 1

    def input(self, msg_type: type, topic: str, parser: Parser) -> None:
        """Subscribe to `topic` as serialized bytes (cdr decodes them, no rclpy message objects).
        With intra-process delivery, the nodes of the process that parse it alike share one
        reader of its same-process messages (InputFanout)."""
        self._parsers[topic] = parser
        self._sender_ids[topic] = expected_sender(topic).encode()
        self.rules.add_input(topic, expected_sender(topic))
        # a C-level partial, not a closure: one Python frame less a message
        callback = partial(self.delay.hold if self.receive_delay_s > 0 else self._handle_input, topic)
        local = None
        bus = intra_process.bus()
        if bus is not None and self.receive_delay_s == 0:  # --delay: each node holds its own messages back
            key = (InputFanout, topic, parser.__qualname__)
            fanout = bus.shared.get(key)
            if fanout is None:
                fanout = local = bus.shared[key] = InputFanout(topic, parser, self._sender_ids[topic], self.dt_ns)
            else:
                local = intra_process.SHARED
            fanout.nodes.append(self)
        sub = raw_subscription(self, msg_type, topic, callback, profile_for(topic, self.steps), local=local)
        self._mission_subs.append(sub)
        self._input_subs[topic] = sub

    def matched(self) -> bool:
        """Every publisher sees all its planned subscribers and every input has a publisher."""
        for pub, topic in self._mission_pubs.items():
            if pub.get_subscription_count() < self._expected_subs.get(topic, 0):
                return False
        return all(sub.get_publisher_count() >= 1 for sub in self._mission_subs)

    # --- inputs, into the rules -------------------------------------------------------------
    def _handle_input(self, topic: str, data: bytes) -> None:
        """A message from DDS (or any message, without intra-process delivery); a standby keeps it
        serialized until it takes over (core.held_inputs)."""
        if self.held is not None:
            with contextlib.suppress(cdr.CdrError):  # garbage: the rules would reject it after the takeover too
                self.held.keep(topic, cdr.stamp_ns(data) // self.dt_ns, bytes(data))
            return
        self._accept(topic, decode_input(data, self._parsers[topic], self._sender_ids[topic], self.dt_ns),
                     time.time_ns())

    def _on_clock(self, data: bytes) -> None:
        """lockstep: the clock's time as CDR bytes (its stamp is all a step needs)."""
        try:
            t_ns = cdr.stamp_ns(data)
        except cdr.CdrError:
            self.rules.rejected[CLOCK]["wrong_size"] += 1
            return
        self.rules.on_clock(t_ns)

    def _on_dropped(self, msg: Any) -> None:
        """The clock gave up on these nodes: stop waiting for their messages, leave them out."""
        try:
            k, nodes = parse_dropped(msg)
        except (ValueError, KeyError, TypeError):
            return
        self.rules.drop(k, nodes)

    # --- realtime timer ---------------------------------------------------------------------
    def start_realtime(self, t0_wall: float) -> None:
        """Publish step 0 now; the process's timer then calls tick() at 1/dt, which keeps
        step k at wall time t0 + k dt (one timer for all the nodes of a process: tick_process)."""
        self.rules.start_realtime(t0_wall)

    def due_step(self) -> int:
        """realtime: the step the wall clock has reached (t0 + k dt <= now)."""
        return self.rules.due_step()

    def tick(self, target: int | None = None, due: int | None = None) -> None:
        """realtime: step to `target` (default: the step the wall clock has reached); StepRules.tick."""
        self.rules.tick(target, due)

    # --- what the rules call back -------------------------------------------------------------
    def warn(self, text: str) -> None:
        node_log.warn(self.get_logger(), text, "MissionNode.warn", __file__)  # no caller lookup: node_log

    def on_sources_dropped(self, nodes: set[str]) -> None:
        """Hook: neighbours left the mission (their last values stay where they are)."""

    def on_sources_restored(self, nodes: set[str]) -> None:
        """Hook: neighbours that were dropped publish again."""

    def rejoin(self, k: int, inputs: dict[str, tuple]) -> None:
        """Hook of a restarted node (or, realtime, one resumed far behind after a pause): its
        step-k state from its neighbours' inputs."""
        raise NotImplementedError(f"{self.role} nodes cannot rejoin a mission")

    def compute(self, k: int, inputs: dict[str, tuple]) -> None:  # pragma: no cover - abstract
        """Step k from {topic: (step of the message, payload)}: step k-1 in lockstep, the
        latest received in realtime."""
        raise NotImplementedError

    def publish_step(self, k: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def publish_diagnostics(self, k: int) -> None:
        """Every DIAGNOSTICS_EVERY steps (at the node's phase) and at the last: counts on
        /diagnostics (and the bag)."""
        if not diagnostics_step(k, self.steps, self._diagnostics_phase):
            return
        received, rejected = self.rules.received, self.rules.rejected
        for topic, sub in self._input_subs.items():
            owner = self.rules.inbox.owner[topic]
            extra = sub.get_publisher_count() - 1 - (owner in self.rules.rejoin_at)  # a respawn's standby: 2
            if extra > 0 and self.extra_publishers.get(topic) != extra:
                self.get_logger().warning(f"{topic} has {extra} publisher(s) besides its owner "
                                          f"{owner}: another process claims its name")
            if extra > 0:
                self.extra_publishers[topic] = extra
        n_rejected = sum(sum(r.values()) for r in rejected.values())
        warn = n_rejected or self.extra_publishers
        message = f"{n_rejected} rejected, {len(self.extra_publishers)} topics with extra publishers" if warn else "ok"
        values = [(f"received {t}", str(n)) for t, n in sorted(received.items())]
        values += [(f"rejected {t} {r}", str(n))
                   for t, reasons in sorted(rejected.items()) for r, n in sorted(reasons.items())]
        values += [(f"extra_publishers {t}", str(n)) for t, n in sorted(self.extra_publishers.items())]
        level = DIAGNOSTIC_WARN if warn else DIAGNOSTIC_OK
        self.publish(self.pub_diagnostics, cdr.encode_diagnostics(k * self.dt_ns, self.get_name(), level, message,
                                                                  values))

    def report(self) -> dict[str, Any]:
        """What the node says about its run at shutdown (counts, timing)."""
        rules = self.rules
        out: dict[str, Any] = {"node": self.get_name(), "role": self.role, "steps": rules.k,
                               "sent": dict(self.sent), "received": dict(rules.received),
                               "rejected": {t: dict(r) for t, r in rules.rejected.items()},
                               "extra_publishers": dict(self.extra_publishers),
                               "dropped_sources": dict(rules.dropped_sources),
                               "source_events": [list(e) for e in rules.source_events],
                               "health": self.health.health.to_dict()}
        ages = [us for log in self.received_us.us.values() for us in log.values()]
        if ages:
            age = np.array(ages) / 1e3
            out["message_age_ms"] = {"min": float(age.min()), "p50": float(np.percentile(age, 50)),
                                     "p99": float(np.percentile(age, 99)), "n": int(age.size)}
        if rules.t0_wall is not None:  # the orchestrator pairs them into latency_ms (uav_sim.analysis.latency)
            out["published_us"] = self.published_us.encode()
            out["received_us"] = self.received_us.encode()
        if len(rules.step_wall) > 2:
            periods = np.diff(rules.step_wall) * 1e3
            out["period_ms"] = {"mean": float(periods.mean()), "std": float(periods.std()),
                                "min": float(periods.min()), "max": float(periods.max()),
                                "p99": float(np.percentile(periods, 99))}
            out["missed_periods"] = int(rules.catch_up_steps)
            out["rejoins_after_pause"] = int(rules.rejoins_after_pause)
            out["spare_ticks"] = int(rules.spare_ticks)
        return out


def tick_process(nodes: list[MissionNode], due: int) -> None:
    """One realtime timer tick of a process's mission nodes, the wall clock at step `due`
    (core.step_rules.tick_all: a late tick runs the missed steps one at a time, every node
    each step). Each node's messages are handed over as soon as its step is done
    (intra-process delivery: `held`); the recorder takes the tick's messages once, at its end."""
    with batched():
        tick_all([n.rules for n in nodes], due, held)
