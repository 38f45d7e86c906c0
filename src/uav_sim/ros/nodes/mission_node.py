"""Shared machinery of the mission nodes: parameters, inputs per step, lockstep and realtime.

A node declares ROS parameters `scenario_file` (the resolved scenario YAML the
orchestrator writes) and `mode` (lockstep | realtime). Everything else, identity and
wiring included, follows from the scenario.

lockstep: the node computes step k once /clock has reached k*dt *and* it holds the
messages of step k-1 of every input; messages may arrive in any order, so they wait in
a per-step inbox. realtime: a wall-clock timer at 1/dt steps with the latest values.
"""

from __future__ import annotations

import time
from collections import defaultdict, deque
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.publisher import Publisher
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from uav_msgs_py import cdr, convert
from uav_msgs_py.topics import CLOCK, DIAGNOSTICS, DROPPED, diagnostics_phase, diagnostics_step, expected_sender
from uav_msgs_py.validation import check_sender, check_step
from uav_sim.analysis.latency import StepLog
from uav_sim.core.health import monitor_for, warm_up
from uav_sim.core.local_world import realtime_inputs
from uav_sim.core.plan import expected_subscribers, mission_plan
from uav_sim.ros.nodes.node_params import mission_parameters, rejoin_schedule
from uav_sim.ros.transport import intra_process
from uav_sim.ros.transport.intra_process import batched, held, raw_publisher, raw_subscription
from uav_sim.ros.transport.qos_profiles import profile_for

# serialized message -> (sender, payload or the reason it is invalid); raises cdr.CdrError
Parser = Callable[[bytes], tuple[bytes, tuple | str]]


def parse_dropped(msg: Any) -> tuple[int, set[str]]:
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
    """(step, payload, reason to reject it or None) of a serialized input, before the step check."""
    try:
        step = cdr.stamp_ns(data) // dt_ns
        sender, payload = parse(data)
    except cdr.CdrError:
        return -1, None, "wrong_size"  # truncated or malformed bytes
    return step, payload, check_sender(sender, sender_id) or (payload if isinstance(payload, str) else None)


STALE_STEPS = 50  # realtime: a neighbour silent this many steps (0.5 s at 100 Hz) is left out until it returns


class MissionNode(Node):
    """Base class: subclasses declare inputs and outputs, and implement compute(k)."""

    role = "node"

    def __init__(self, name: str, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.scenario, self.mode, _ = mission_parameters(self)
        self.steps = self.scenario.steps
        self.dt_ns = convert.dt_ns(self.scenario.dt)
        plan = mission_plan(self.scenario, self.mode)
        self._expected_subs = expected_subscribers(plan)
        self.k = -1  # last step published
        self.clock_k = -1
        self.done = False
        self.sent: dict[str, int] = defaultdict(int)
        self.rejected: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))  # topic -> reason -> n
        self.extra_publishers: dict[str, int] = {}  # input topic -> publishers beyond its owner
        self.received: dict[str, int] = defaultdict(int)
        self._inbox: dict[str, dict[int, tuple]] = {}
        self._parked: dict[str, dict[int, tuple]] = {}  # lockstep: inputs of dropped nodes, kept aside
        self._latest: dict[str, tuple] = {}
        self._before: dict[str, tuple] = {}  # realtime: the message the latest one replaced
        self._stale_check_at = 0  # realtime: no input can be STALE_STEPS old before this step
        self._parsers: dict[str, Parser] = {}
        self._senders: dict[str, str] = {}
        self._sender_ids: dict[str, bytes] = {}  # the same, as header.frame_id bytes
        self._input_subs: dict[str, Any] = {}
        self._mission_pubs: dict = {}  # publisher -> its topic (rclpy's topic_name asks rcl every time)
        self._mission_subs: list = []
        self.t0_wall = None
        self.step_wall: list[float] = []  # realtime: wall time of each step (jitter statistics)
        # realtime: per topic and step, microseconds after the step was due (t0 + k dt) at
        # which this node published it / an input's callback ran. An input's value is the
        # message's age; paired with its publisher's log after the run, its latency
        self.published_us = StepLog(self.steps)
        self.received_us = StepLog(self.steps)
        self._publishing_step = 0
        self.dropped_sources: dict[str, int] = {}  # neighbour node -> the step it was dropped at
        self.source_events: list[tuple[int, str, str]] = []  # (step, node, "dropped" | "restored")
        self.kill_at_step: int | None = None  # fault injection (the worker sets these)
        self.pause_at: tuple[int, float, Callable[[float], None]] | None = None
        # --respawn: node -> the step it publishes again; a restarted node gets its last true
        # state here (the worker sets it) and takes the rest from its neighbours (rejoin)
        self.rejoin_at = rejoin_schedule(self)
        self.rejoin_state: np.ndarray | None = None
        self._rejoined_sources: set[str] = set()
        self.health = monitor_for(self.scenario)  # uav_sim.core.health checks the subclasses feed every step
        warm_up()  # its kernels compiled or loaded now, not in the first (timed) step
        # --delay: no kernel delay queue on this machine, so it is emulated here, on receipt
        self.declare_parameter("receive_delay_ms", 0.0)
        self.receive_delay_s = float(self.get_parameter("receive_delay_ms").value) / 1000.0
        self._delayed: deque = deque()
        if self.receive_delay_s > 0:
            self.create_timer(0.002, self._release_delayed)
        if self.mode == "lockstep":
            self._mission_subs.append(raw_subscription(self, Clock, CLOCK, self._on_clock,
                                                       profile_for(CLOCK, self.steps)))
            self.create_subscription(String, DROPPED, self._on_dropped, profile_for(DROPPED))
        from diagnostic_msgs.msg import DiagnosticArray

        self.pub_diagnostics = self.output(DiagnosticArray, DIAGNOSTICS)
        self._diagnostics_phase = diagnostics_phase(name)

    # --- endpoints --------------------------------------------------------------------------
    def output(self, msg_type: type, topic: str) -> Publisher:
        pub = raw_publisher(self, msg_type, topic, profile_for(topic, self.steps))
        self._mission_pubs[pub] = topic
        return pub

    def publish(self, pub: Publisher, msg: Any) -> None:
        topic = self._mission_pubs[pub]
        if self.t0_wall is not None and topic != DIAGNOSTICS:
            self.published_us.mark(topic, self._publishing_step, self._us_after_due(self._publishing_step))
        pub.publish(msg)
        self.sent[topic] += 1

    def input(self, msg_type: type, topic: str, parser: Parser) -> None:
        """Subscribe to `topic` as serialized bytes (cdr decodes them, no rclpy message objects).
        With intra-process delivery, the nodes of the process that parse it alike share one
        reader of its same-process messages (InputFanout)."""
        self._parsers[topic] = parser
        self._senders[topic] = expected_sender(topic)
        self._sender_ids[topic] = expected_sender(topic).encode()
        self._inbox[topic] = {}
        # a C-level partial, not a closure: one Python frame less a message
        callback = partial(self._delay_input if self.receive_delay_s > 0 else self._handle_input, topic)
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

    # --- inputs -----------------------------------------------------------------------------
    def newest_possible_step(self, now_ns: int | None = None) -> int:
        """The latest step a neighbour can have published: lockstep, one past our clock; realtime,
        the wall-clock step (at now_ns, default now) plus two (timer jitter, clocks of other hosts)."""
        if self.mode == "lockstep":
            if self.rejoin_state is not None:  # restarted: the clock holds everyone at our rejoin step
                return max(self.clock_k + 1, self.rejoin_at[self.get_name()])
            return self.clock_k + 1
        if self.t0_wall is None:
            return 2
        return ((time.time_ns() if now_ns is None else now_ns) - self._t0_wall_ns) // self.dt_ns + 2

    def _us_after_due(self, step: int, now_ns: int | None = None) -> int:
        """realtime: microseconds from the wall time step was due (t0 + k dt) to now_ns (default now)."""
        return ((time.time_ns() if now_ns is None else now_ns) - self._t0_wall_ns - step * self.dt_ns) // 1000

    def _delay_input(self, topic: str, msg: Any) -> None:
        """--delay: held back, then handled as if it had just arrived (_release_delayed)."""
        self._delayed.append((time.monotonic() + self.receive_delay_s, topic, msg))

    def _release_delayed(self) -> None:
        now = time.monotonic()
        while self._delayed and self._delayed[0][0] <= now:
            _, topic, msg = self._delayed.popleft()
            self._handle_input(topic, msg)

    def _handle_input(self, topic: str, data: bytes) -> None:
        """A message from DDS (or any message, without intra-process delivery)."""
        self._accept(topic, decode_input(data, self._parsers[topic], self._sender_ids[topic], self.dt_ns),
                     time.time_ns())

    def _accept(self, topic: str, verdict: tuple[int, Any, str | None], now_ns: int) -> None:
        """An input decoded (decode_input) and heard at now_ns: checked, counted, kept."""
        step, payload, reason = verdict
        if reason is None:
            reason = check_step(step, self.newest_possible_step(now_ns))
        if reason is not None:  # dropped before it can touch the algorithms, and counted
            self.rejected[topic][reason] += 1
            return
        self.received[topic] += 1
        if self.t0_wall is not None:  # realtime: how old the value is when it arrives
            self.received_us.mark(topic, step, self._us_after_due(step, now_ns))
        if self.mode == "lockstep":
            box = self._inbox.get(topic)
            (box if box is not None else self._parked[topic])[step] = payload
            self.advance()
        else:
            old = self._latest.get(topic)
            if old is not None:
                if old[0] < step:
                    self._before[topic] = old
                elif step < old[0]:
                    self._stale_check_at = 0  # an older message than the one it replaces: look again
            self._latest[topic] = (step, payload)
            owner = self._senders[topic]
            if owner in self.dropped_sources and step >= self.k - STALE_STEPS:
                self._stale_check_at = 0
                del self.dropped_sources[owner]  # it is back: take it into the sums again
                self.source_events.append((step, owner, "restored"))
                self.get_logger().warning(f"{owner} publishes again: back in the consensus")
                self.on_sources_restored({owner})

    def _on_dropped(self, msg: Any) -> None:
        """The clock gave up on these nodes: stop waiting for their messages, leave them out."""
        try:
            k, nodes = parse_dropped(msg)
        except (ValueError, KeyError, TypeError):
            return
        new = {n for n in nodes if n not in self.dropped_sources and n != self.get_name()}
        mine = {n for n in new if n in self._senders.values()}
        for n in new:
            self.dropped_sources[n] = k
            if n in mine:
                self.source_events.append((k, n, "dropped"))
        if not mine:
            return
        for topic, owner in self._senders.items():
            if owner in mine:
                self._parked[topic] = self._inbox.pop(topic, None) or {}
                self._latest.pop(topic, None)
                self._before.pop(topic, None)
        self.get_logger().warning(f"dropped {', '.join(sorted(mine))} at step {k} (the clock timed out on it)")
        self.on_sources_dropped(mine)
        self.advance()

    def on_sources_dropped(self, nodes: set[str]) -> None:
        """Hook: neighbours left the mission (their last values stay where they are)."""

    def on_sources_restored(self, nodes: set[str]) -> None:
        """Hook: neighbours that were dropped publish again."""

    def rejoin(self, k: int, inputs: dict[str, tuple]) -> None:
        """Hook of a restarted node: its step-k state from its neighbours' inputs."""
        raise NotImplementedError(f"{self.role} nodes cannot rejoin a mission")

    def _restore_rejoined(self, k: int) -> None:
        """lockstep: from the step after its rejoin step, a respawned neighbour's messages are
        inputs again (every node switches at the same step, so the run stays deterministic)."""
        back = {n for n, step in self.rejoin_at.items()
                if n in self.dropped_sources and k > step and n not in self._rejoined_sources}
        if not back:
            return
        self._rejoined_sources |= back  # once: a node that fails again stays out
        for topic, owner in self._senders.items():
            if owner in back:
                box = self._parked.pop(topic, {})
                self._inbox[topic] = {s: v for s, v in box.items() if s >= k - 1}
        for n in sorted(back):
            del self.dropped_sources[n]
            self.source_events.append((k, n, "restored"))
        self.get_logger().warning(f"{', '.join(sorted(back))} rejoined: back in the consensus from step {k}")
        self.on_sources_restored(back)

    def _drop_stale(self, k: int) -> None:
        """Realtime: leave out the neighbours whose newest message is STALE_STEPS old.

        None can go stale before the step after the oldest newest message is STALE_STEPS old,
        so the inputs are looked at again only from then (_stale_check_at; an input's newest
        step can only fall when an older message arrives after a newer one, or when a dropped
        neighbour returns, and both look again at once)."""
        if k < self._stale_check_at:
            return
        stale = set()
        oldest = k
        for topic, owner in self._senders.items():
            latest = self._latest.get(topic)
            newest = latest[0] if latest else 0
            if owner not in self.dropped_sources:
                if k - newest > STALE_STEPS:
                    stale.add(owner)
                else:
                    oldest = min(oldest, newest)
        self._stale_check_at = oldest + STALE_STEPS + 1
        if stale:
            for owner in sorted(stale):
                self.dropped_sources[owner] = k
                self.source_events.append((k, owner, "dropped"))
            self.get_logger().warning(f"nothing from {', '.join(sorted(stale))} for {STALE_STEPS} steps: "
                                      f"left out from step {k} until it publishes again")
            self.on_sources_dropped(stale)

    def _check_fault(self, k: int) -> None:
        if self.kill_at_step is not None and k >= self.kill_at_step:
            import os
            import signal

            os.kill(os.getpid(), signal.SIGKILL)  # the injected fault: no clean-up, like a crash
        if self.pause_at is not None and k >= self.pause_at[0]:
            _, seconds, pause = self.pause_at
            self.pause_at = None
            pause(seconds)

    def _on_clock(self, data: bytes) -> None:
        """lockstep: the clock's time as CDR bytes (its stamp is all a step needs)."""
        try:
            t_ns = cdr.stamp_ns(data)
        except cdr.CdrError:
            self.rejected[CLOCK]["wrong_size"] += 1
            return
        self.clock_k = max(self.clock_k, t_ns // self.dt_ns)
        self.advance()

    def inputs_of(self, k: int) -> dict[str, tuple] | None:
        """lockstep: {topic: (k, payload)} of step k (all inputs), or None while one is missing."""
        out = {}
        for topic, box in self._inbox.items():
            if k not in box:
                return None
            out[topic] = (k, box[k])
        return out

    def _drop_before(self, k: int) -> None:
        for box in self._inbox.values():
            for old in [s for s in box if s < k]:
                del box[old]

    # --- stepping ---------------------------------------------------------------------------
    def advance(self) -> None:
        """lockstep: publish every step that the clock and the inbox allow."""
        while not self.done and self.k < self.clock_k:
            k = self.k + 1
            if self.rejoin_state is not None:  # restarted: come back at the scheduled step
                k = self.rejoin_at[self.get_name()]
                inputs = self.inputs_of(k - 1) if self.clock_k >= k else None
                if inputs is None:
                    return
                self._rejoin_now(k, inputs)
                continue
            self._check_fault(k)
            self._restore_rejoined(k)
            if k == 0:
                self.publish_step(0)
            else:
                inputs = self.inputs_of(k - 1)
                if inputs is None:
                    return
                self.compute(k, inputs)
                self._drop_before(k)
                self.publish_step(k)
            self._diagnostics(k)
            self.k = k
            self.done = self.k >= self.steps

    def _rejoin_now(self, k: int, inputs: dict[str, tuple]) -> None:
        self.rejoin(k, inputs)
        self.rejoin_state = None
        self._drop_before(k)
        self._publishing_step = k
        self.publish_step(k)
        self._diagnostics(k)
        self.k = k
        self.source_events.append((k, self.get_name(), "rejoined"))
        self.get_logger().warning(f"restarted: rejoined the mission at step {k} from its neighbours' state")

    def start_realtime(self, t0_wall: float) -> None:
        """Publish step 0 now; the process's timer then calls tick() at 1/dt, which keeps
        step k at wall time t0 + k dt (one timer for all the nodes of a process)."""
        self.t0_wall = t0_wall
        self._t0_wall_ns = int(t0_wall * 1e9)
        self._t0_mono = time.monotonic() - (time.time() - t0_wall)
        self.catch_up_steps = 0
        self.spare_ticks = 0
        if self.rejoin_state is not None:  # restarted: no step 0, the timer rejoins when it can
            return
        self.publish_step(0)
        self._diagnostics(0)
        self.k = 0
        self.step_wall.append(time.monotonic())

    def due_step(self) -> int:
        """realtime: the step the wall clock has reached (t0 + k dt <= now)."""
        return min(self.steps, int((time.monotonic() - self._t0_mono) / self.scenario.dt + 1e-6))

    def tick(self, target: int | None = None, due: int | None = None) -> None:
        """Step to `target` (default: the step the wall clock has reached). `due` is the step
        the process's tick read for all its nodes (default: target); the steps before it are
        late, run in a catch-up (counted as missed periods), so every node keeps mission
        time = wall time and no node drifts behind its neighbours. The worker runs a catch-up
        one step at a time for every node (tick(s, due) for each missed s). A tick with no
        step due yet (an executor firing a timer early) does nothing: step k is never
        published before t0 + k dt."""
        if self.done:
            return
        if self._delayed:
            self._release_delayed()
        target = self.due_step() if target is None else min(self.steps, target)
        due = target if due is None else min(self.steps, due)
        if self.rejoin_state is not None:
            # restarted: at the due step, once the scheduled step has come and every input has been heard
            if target < due or target < self.rejoin_at[self.get_name()] or not all(t in self._latest
                                                                                 for t in self._inbox):
                return
            self._rejoin_now(target, dict(self._latest))
            self.step_wall.append(time.monotonic())
            return
        if target <= self.k:
            if target == due:
                self.spare_ticks += 1
            return
        self.catch_up_steps += max(0, min(target, due - 1) - self.k)
        while self.k < target:
            k = self.k + 1
            self._check_fault(k)
            self._drop_stale(k)
            self.compute(k, realtime_inputs(k, self._latest, self._before))
            self._publishing_step = k
            self.publish_step(k)
            self._diagnostics(k)
            self.k = k
        if self.k >= due:  # one period a tick, however many steps it ran (jitter statistics)
            self.step_wall.append(time.monotonic())
        if self.k >= self.steps:
            self.done = True

    def _diagnostics(self, k: int) -> None:
        """Every DIAGNOSTICS_EVERY steps (at the node's phase) and at the last: counts on
        /diagnostics (and the bag)."""
        if not diagnostics_step(k, self.steps, self._diagnostics_phase):
            return
        for topic, sub in self._input_subs.items():
            extra = sub.get_publisher_count() - 1
            if extra > 0 and self.extra_publishers.get(topic) != extra:
                self.get_logger().warning(f"{topic} has {extra} publisher(s) besides its owner "
                                          f"{self._senders[topic]}: another process claims its name")
            if extra > 0:
                self.extra_publishers[topic] = extra
        rejected = sum(sum(r.values()) for r in self.rejected.values())
        warn = rejected or self.extra_publishers
        message = f"{rejected} rejected, {len(self.extra_publishers)} topics with extra publishers" if warn else "ok"
        values = [(f"received {t}", str(n)) for t, n in sorted(self.received.items())]
        values += [(f"rejected {t} {r}", str(n))
                   for t, reasons in sorted(self.rejected.items()) for r, n in sorted(reasons.items())]
        values += [(f"extra_publishers {t}", str(n)) for t, n in sorted(self.extra_publishers.items())]
        level = DIAGNOSTIC_WARN if warn else DIAGNOSTIC_OK
        self.publish(self.pub_diagnostics, cdr.encode_diagnostics(k * self.dt_ns, self.get_name(), level, message,
                                                                  values))

    def compute(self, k: int, inputs: dict[str, tuple]) -> None:  # pragma: no cover - abstract
        """Step k from {topic: (step of the message, payload)}: step k-1 in lockstep, the
        latest received in realtime."""
        raise NotImplementedError

    def publish_step(self, k: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def report(self) -> dict[str, Any]:
        """What the node says about its run at shutdown (counts, timing)."""
        out: dict[str, Any] = {"node": self.get_name(), "role": self.role, "steps": self.k,
                               "sent": dict(self.sent), "received": dict(self.received),
                               "rejected": {t: dict(r) for t, r in self.rejected.items()},
                               "extra_publishers": dict(self.extra_publishers),
                               "dropped_sources": dict(self.dropped_sources),
                               "source_events": [list(e) for e in self.source_events],
                               "health": self.health.health.to_dict()}
        ages = [us for log in self.received_us.us.values() for us in log.values()]
        if ages:
            age = np.array(ages) / 1e3
            out["message_age_ms"] = {"min": float(age.min()), "p50": float(np.percentile(age, 50)),
                                     "p99": float(np.percentile(age, 99)), "n": int(age.size)}
        if self.t0_wall is not None:  # the orchestrator pairs them into latency_ms (uav_sim.analysis.latency)
            out["published_us"] = self.published_us.encode()
            out["received_us"] = self.received_us.encode()
        if len(self.step_wall) > 2:
            periods = np.diff(self.step_wall) * 1e3
            out["period_ms"] = {"mean": float(periods.mean()), "std": float(periods.std()),
                                "min": float(periods.min()), "max": float(periods.max()),
                                "p99": float(np.percentile(periods, 99))}
            out["missed_periods"] = int(getattr(self, "catch_up_steps", 0))
            out["spare_ticks"] = int(getattr(self, "spare_ticks", 0))
        return out


def tick_process(nodes: list[MissionNode], due: int) -> None:
    """One realtime timer tick of a process's mission nodes, the wall clock at step `due`
    (read once for the whole tick: a node late in the tick steps with the others).

    A late tick runs the missed steps one at a time, every node each step, so step s uses
    the neighbours' step s-1 values as a tick on time does (not each node all of its missed
    steps on values frozen at the tick's start). Each node's messages are handed over as
    soon as its step is done (intra-process delivery: `held`)."""
    first = min((n.k for n in nodes if not n.done and n.rejoin_state is None), default=due) + 1
    with batched():  # the recorder takes the tick's messages once, at its end
        for step in range(min(first, due), due + 1):
            for n in nodes:
                with held():
                    n.tick(step, due)
