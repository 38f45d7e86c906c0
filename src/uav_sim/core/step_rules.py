"""When a mission node computes and publishes a step, and what it does with its inputs (pure: no ROS).

A ROS node (uav_sim.ros.nodes.mission_node) owns the endpoints and the timers; it hands
every decoded input to StepRules.accept, the lockstep clock to on_clock, the clock's
"dropped" notice to drop, and in realtime calls tick from its timer. StepRules calls back
into the node (the StepHost methods) to compute, publish, rejoin and log.

lockstep: step k is computed once the clock has reached k and the node holds every input's
message of step k-1 (core.inbox). A neighbour the clock drops is no longer waited for; one
a respawn brings back is an input again from the step after its rejoin step, at every node,
unless the clock drops it again at that step.

realtime: step k is due at wall time t0 + k dt and computed from the latest message of each
input. A late tick runs the missed steps (counted as missed periods); a node resumed far
behind rejoins instead; a neighbour silent for STALE_STEPS steps is left out until it returns.
"""

from __future__ import annotations

import time
from collections import defaultdict
from typing import Any

from uav_msgs_py.validation import KinematicLimits, KinematicTrack, check_step
from uav_sim.core.faults import DelayLine, Faults
from uav_sim.core.inbox import PAUSE_REJOIN_STEPS, STALE_STEPS, Inbox
from uav_sim.core.kinematics import kinematic_limits  # noqa: F401 - re-exported (the nodes' check)
from uav_sim.core.step_host import StepHost, StepLogLike, Verdict

__all__ = ["PAUSE_REJOIN_STEPS", "STALE_STEPS", "DelayLine", "Faults", "StepHost", "StepLogLike", "StepRules",
           "kinematic_limits"]



class StepRules:
    """The step state of one mission node `name` (mode "lockstep" or "realtime") and its rules.

    k is the last step published, clock_k (lockstep) the clock's step; the node is done once
    it has published step `steps`. dropped_sources maps a neighbour left out to the step it
    was dropped at; source_events lists (step, node, "dropped" | "restored" | "rejoined").
    A restarted node has rejoin_state set (its last true state, which host.rejoin reads) and
    comes back at its step in rejoin_at. A warm standby (standby set) hears its inputs and steps
    nothing until take_over makes it the restarted node."""

    def __init__(self, host: StepHost, name: str, *, mode: str, steps: int, dt: float, dt_ns: int,
                 received_log: StepLogLike, rejoin_at: dict[str, int] | None = None,
                 delay: DelayLine | None = None) -> None:
        self.host, self.name, self.mode, self.steps, self.dt, self.dt_ns = host, name, mode, steps, dt, dt_ns
        self.lockstep = mode == "lockstep"
        self.k = -1  # last step published
        self.clock_k = -1
        self.done = False
        self.inbox = Inbox()
        self.received: dict[str, int] = defaultdict(int)
        self.rejected: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))  # topic -> reason -> n
        self.kinematic: dict[str, KinematicTrack] = {}  # consensus inputs: their sender's last accepted estimate
        self.received_log = received_log  # realtime: per topic and step, the message's age when heard
        self.dropped_sources: dict[str, int] = {}
        self.source_events: list[tuple[int, str, str]] = []
        self.rejoin_at = rejoin_at if rejoin_at is not None else {}
        self.rejoin_state: Any = None
        self.standby = False  # a respawn's warm standby of this node, until take_over
        self.rejoined_wall: float | None = None  # time.time() of the rejoin (its first step published again)
        self._rejoined_sources: set[str] = set()  # respawned neighbours settled: taken back, or given up on
        self._said_no_neighbour = False
        self.faults = Faults()
        self.delay = delay
        self.t0_wall: float | None = None  # realtime, from start_realtime
        self.t0_wall_ns = 0
        self.t0_mono = 0.0
        self.publishing_step = 0  # realtime: the step the node is publishing (its outputs' latency log)
        self.catch_up_steps = 0  # realtime: missed periods (late steps run in a catch-up)
        self.spare_ticks = 0  # realtime: ticks with no step due
        self.step_wall: list[float] = []  # realtime: monotonic time of each period (jitter statistics)
        self.pause_rejoin = False  # realtime: resumes far behind by rejoining (a UAV node: host.rejoin)
        # the due step and the time it was first found behind at (StepRules._rejoin_if_behind)
        self.rejoins_after_pause, self._behind_since_due = 0, None
        # realtime: the last tick's due step; a node with no tick for over PAUSE_REJOIN_STEPS is stopped until caught up
        self._tick_due, self._stopped = 0, False

    def add_input(self, topic: str, owner: str) -> None:
        """An input topic that node `owner` publishes."""
        self.inbox.add(topic, owner)

    def check_kinematics(self, topic: str, limits: KinematicLimits, start: tuple | None = None) -> None:
        """Reject (reason "kinematic") a message of this consensus input that jumps from its sender's
        last one; start: its step-0 (xi, xi'), which the scenario gives everyone, seeds the track."""
        self.kinematic[topic] = KinematicTrack(limits)
        if start is not None:
            self.kinematic[topic].seed(0, *start)

    def forget_senders(self, nodes: set[str]) -> None:
        """A respawn, a rejoin or a drop: the next message of these nodes re-seeds their kinematic check."""
        for topic, track in self.kinematic.items():
            if self.inbox.owner[topic] in nodes:
                track.reset()

    # --- inputs ---------------------------------------------------------------------------
    def newest_possible_step(self, now_ns: int | None = None) -> int:
        """The latest step a neighbour can have published: lockstep, one past our clock; realtime,
        the wall-clock step (at now_ns, default now) plus two (timer jitter, clocks of other hosts)."""
        if self.lockstep:
            if self.rejoin_state is not None:  # restarted: the clock holds everyone at our rejoin step
                return max(self.clock_k + 1, self.rejoin_at[self.name])
            return self.clock_k + 1
        if self.t0_wall is None:
            return 2
        return ((time.time_ns() if now_ns is None else now_ns) - self.t0_wall_ns) // self.dt_ns + 2

    def us_after_due(self, step: int, now_ns: int | None = None) -> int:
        """realtime: microseconds from the wall time step was due (t0 + k dt) to now_ns (default now)."""
        return ((time.time_ns() if now_ns is None else now_ns) - self.t0_wall_ns - step * self.dt_ns) // 1000

    def accept(self, topic: str, verdict: Verdict, now_ns: int) -> None:
        """An input decoded (step, payload, reason or None) and heard at now_ns: checked, counted, kept.
        A message rejected here never reaches the algorithms; lockstep then steps as far as it can."""
        step, payload, reason = verdict
        if reason is None:
            reason = check_step(step, self.newest_possible_step(now_ns))
        if reason is None and topic in self.kinematic:
            reason = self.kinematic[topic].check(step, payload[0], payload[1])
        if reason is not None:
            self.rejected[topic][reason] += 1
            return
        self.received[topic] += 1
        if self.t0_wall is not None:  # realtime: how old the value is when it arrives
            self.received_log.mark(topic, step, self.us_after_due(step, now_ns))
        if self.lockstep:
            self.inbox.put(topic, step, payload)
            self.advance()
            return
        self.inbox.put_latest(topic, step, payload)
        owner = self.inbox.owner[topic]
        if owner in self.dropped_sources and step >= self.k - STALE_STEPS:  # it is back: in the sums again
            self.inbox.look_again()
            del self.dropped_sources[owner]
            self.source_events.append((step, owner, "restored"))
            self.host.warn(f"{owner} publishes again: back in the consensus")
            self.host.on_sources_restored({owner})

    # --- drop, restore, rejoin ------------------------------------------------------------
    def drop(self, k: int, nodes: set[str]) -> None:
        """lockstep: the clock gave up on these nodes at step k: stop waiting for their messages, leave them out."""
        if self.rejoin_state is not None and self.name in nodes and k >= self.rejoin_at[self.name]:
            self._given_up(k)
            return
        self._give_up_rejoins(k, nodes)
        new = {n for n in nodes if n not in self.dropped_sources and n != self.name}
        mine = {n for n in new if n in self.inbox.owner.values()}
        for n in new:
            self.dropped_sources[n] = k
            if n in mine:
                self.source_events.append((k, n, "dropped"))
        if not mine:
            return
        self.forget_senders(mine)
        self.inbox.park(mine)
        self.host.warn(f"dropped {', '.join(sorted(mine))} at step {k} (the clock timed out on it)")
        self.host.on_sources_dropped(mine)
        self.advance()

    def _given_up(self, k: int) -> None:
        """lockstep: this restarted node had not rejoined when the clock gave up on it at step k (it
        never heard its neighbours' messages of its rejoin step): out of the mission, done, instead
        of waiting for a step that its neighbours have flown past."""
        self.rejoin_state, self.done = None, True
        self.source_events.append((k, self.name, "given up"))
        held = {t: sorted(box)[:1] + sorted(box)[-1:] for t, box in self.inbox.boxes.items()}
        self.host.warn(f"restarted, and the clock gave up on it at step {k} before it could rejoin: out of "
                       f"the mission (steps held of each input, first and last: {held}; clock at {self.clock_k})")

    def _give_up_rejoins(self, k: int, nodes: set[str]) -> None:
        """lockstep: a respawned neighbour the clock drops again at or after its rejoin step is not
        taken back after it: waiting for it would stall this node until the clock dropped it too,
        and every UAV, the newcomer included, would then leave this node out (docs/faults.md)."""
        again = {n for n in nodes if n in self.dropped_sources and n not in self._rejoined_sources
                 and n in self.rejoin_at and k >= self.rejoin_at[n]}
        if not again:
            return
        self._rejoined_sources |= again  # settled: stays out, like a node that fails again
        for n in sorted(again):
            self.dropped_sources[n] = k
            if n in self.inbox.owner.values():
                self.source_events.append((k, n, "dropped"))
        self.host.warn(f"{', '.join(sorted(again))} did not rejoin at its step: left out (the clock gave up on it)")

    def restore_rejoined(self, k: int) -> None:
        """lockstep: from the step after its rejoin step, a respawned neighbour's messages are
        inputs again (every node switches at the same step, so the run stays deterministic)."""
        back = {n for n, step in self.rejoin_at.items()
                if n in self.dropped_sources and k > step and n not in self._rejoined_sources}
        if not back:
            return
        self._rejoined_sources |= back  # once: a node that fails again stays out
        self.forget_senders(back)
        self.inbox.unpark(back, k)
        for n in sorted(back):
            del self.dropped_sources[n]
            self.source_events.append((k, n, "restored"))
        self.host.warn(f"{', '.join(sorted(back))} rejoined: back in the consensus from step {k}")
        self.host.on_sources_restored(back)

    def drop_stale(self, k: int) -> None:
        """realtime: before step k, leave out the neighbours whose newest message is STALE_STEPS old."""
        stale = self.inbox.stale(k, self.dropped_sources)
        if stale:
            self.forget_senders(stale)
            for owner in sorted(stale):
                self.dropped_sources[owner] = k
                self.source_events.append((k, owner, "dropped"))
            self.host.warn(f"nothing from {', '.join(sorted(stale))} for {STALE_STEPS} steps: "
                           f"left out from step {k} until it publishes again")
            self.host.on_sources_dropped(stale)

    def _has_neighbours(self, inputs: dict[str, tuple]) -> bool:
        """A restarted node with every neighbour dropped has no state to rejoin from: it waits (says so once)."""
        if inputs:
            return True
        if not self._said_no_neighbour:
            self._said_no_neighbour = True
            self.host.warn("restarted, and every neighbour is gone: no neighbour to rejoin from, waiting")
        return False

    def take_over(self, state: Any) -> None:
        """The standby's node was killed: from now on it is that node restarted from `state` (its
        last true state), and rejoins as a respawned node does (its inputs are already heard)."""
        self.standby, self.rejoin_state = False, state
        if self.lockstep:
            self.advance()

    def _stand_by(self) -> None:
        """lockstep: a standby keeps only what a rejoin at its step can read (the inputs of the step
        before it), and is done with the mission if it was never needed."""
        self.inbox.drop_before(min(self.clock_k, self.rejoin_at.get(self.name, self.clock_k)) - 1)
        self.done = self.clock_k >= self.steps

    def rejoin_now(self, k: int, inputs: dict[str, tuple], why: str = "restarted") -> None:
        """A restarted (or resumed, realtime) node takes its step-k state from its neighbours'
        inputs and publishes step k."""
        self.rejoined_wall = time.time()
        self.host.rejoin(k, inputs)
        self.rejoin_state = None
        self.inbox.drop_before(k)
        self.publishing_step = k
        self.host.publish_step(k)
        self.host.publish_diagnostics(k)
        self.k = k
        self.source_events.append((k, self.name, "rejoined"))
        self.host.warn(f"{why}: rejoined the mission at step {k} from its neighbours' state")

    # --- lockstep -------------------------------------------------------------------------
    def on_clock(self, t_ns: int) -> None:
        """lockstep: the clock's time; step as far as it and the inbox allow."""
        self.clock_k = max(self.clock_k, t_ns // self.dt_ns)
        if self.standby:
            self._stand_by()
        self.advance()

    def advance(self) -> None:
        """lockstep: publish every step that the clock and the inbox allow."""
        host, inbox = self.host, self.inbox
        while not self.done and not self.standby and self.k < self.clock_k:
            k = self.k + 1
            if self.rejoin_state is not None:  # restarted: come back at the scheduled step
                k = self.rejoin_at[self.name]
                inputs = inbox.inputs_of(k - 1) if self.clock_k >= k else None
                if inputs is None or not self._has_neighbours(inputs):
                    return
                self.rejoin_now(k, inputs)
                continue
            self.faults.check(k)
            self.restore_rejoined(k)
            if k == 0:
                host.publish_step(0)
            else:
                inputs = inbox.inputs_of(k - 1)
                if inputs is None:
                    return
                host.compute(k, inputs)
                inbox.drop_before(k)
                host.publish_step(k)
            host.publish_diagnostics(k)
            self.k = k
            self.done = self.k >= self.steps

    # --- realtime -------------------------------------------------------------------------
    def start_realtime(self, t0_wall: float) -> None:
        """Step 0 at wall time t0_wall (time.time()), published now; tick() then keeps step k
        at t0 + k dt. A restarted node publishes no step 0: its tick rejoins when it can."""
        self.t0_wall = t0_wall
        self.t0_wall_ns = int(t0_wall * 1e9)
        self.t0_mono = time.monotonic() - (time.time() - t0_wall)
        self.catch_up_steps = 0
        self.spare_ticks = 0
        if self.rejoin_state is not None or self.standby:
            return
        self.host.publish_step(0)
        self.host.publish_diagnostics(0)
        self.k = 0
        self.step_wall.append(time.monotonic())

    def due_step(self) -> int:
        """realtime: the step the wall clock has reached (t0 + k dt <= now)."""
        return min(self.steps, int((time.monotonic() - self.t0_mono) / self.dt + 1e-6))

    def tick(self, target: int | None = None, due: int | None = None) -> None:
        """Step to `target` (default: the step the wall clock has reached). `due` is the step
        the process's tick read for all its nodes (default: target); the steps before it are
        late, run in a catch-up (counted as missed periods), so every node keeps mission
        time = wall time and no node drifts behind its neighbours (tick_all runs a catch-up
        one step at a time for every node). A tick with no step due yet (an executor firing
        a timer early) does nothing: step k is never published before t0 + k dt."""
        if self.done:
            return
        if self.standby:
            self._out_if_mission_over("a standby, and never needed")
            return
        if self.delay is not None and self.delay.queue:
            self.delay.release()
        target = self.due_step() if target is None else min(self.steps, target)
        due = target if due is None else min(self.steps, due)
        if due != self._tick_due:  # the first call of a tick (tick_all calls once per step it runs)
            self._stopped |= due - self._tick_due > PAUSE_REJOIN_STEPS
            self._tick_due = due
        if self.rejoin_state is not None:
            # restarted: at the due step, once the scheduled step has come and every input has been heard
            if target < due or target < self.rejoin_at[self.name] or not self.inbox.heard_all():
                self._out_if_mission_over("restarted, and the mission ended before it could rejoin "
                                          f"(every input heard: {self.inbox.heard_all()})")
                return
            self.rejoin_now(target, dict(self.inbox.latest))
            self.step_wall.append(time.monotonic())
            return
        if target <= self.k:
            if target == due:
                self.spare_ticks += 1
            return
        if self._rejoin_if_behind(due):
            return
        self.catch_up_steps += max(0, min(target, due - 1) - self.k)
        self._run_to(target)
        if self.k >= due:  # one period a tick, however many steps it ran (jitter statistics)
            self.step_wall.append(time.monotonic())
        if self.k >= self.steps:
            self.done = True

    def _out_if_mission_over(self, why: str) -> None:
        """realtime: a restarted node (or a standby) still not up STALE_STEPS steps of wall time after
        the last step (time enough for its neighbours' last messages to arrive) is out of the mission:
        done, instead of waiting for messages that no longer come (the run says it never rejoined)."""
        if (time.monotonic() - self.t0_mono) / self.dt < self.steps + STALE_STEPS:
            return
        self.rejoin_state, self.done = None, True
        self.host.warn(f"{why}: out of the mission")

    def _rejoin_if_behind(self, due: int) -> bool:
        """realtime: a node with no tick for over PAUSE_REJOIN_STEPS (stopped, then resumed), that far
        behind the wall clock and every live input, rejoins at the due step from its neighbours'
        latest state as a respawned node does, instead of flying its missed steps on old values.
        One whose inputs lag with it catches up step by step after one tick's wait for the messages
        held meanwhile; so does one that fell behind while it kept ticking (a starved process: its
        vehicle flew every step). True when this tick is done with."""
        if not self.pause_rejoin or due - self.k <= PAUSE_REJOIN_STEPS or not self._stopped:
            self._behind_since_due = None
            self._stopped &= due - self.k > PAUSE_REJOIN_STEPS  # caught up: the stop is over
            return False
        estimates = self.kinematic or self.inbox.latest  # the consensus inputs, those a rejoin reads
        alive = [s for t, (s, _) in self.inbox.latest.items() if t in estimates and due - s <= STALE_STEPS]
        if alive and min(alive) - self.k > PAUSE_REJOIN_STEPS:
            self.faults.check(due)  # a fault before the due step still acts (its steps are not computed)
            self.drop_stale(due)
            if not {self.inbox.owner[t] for t in estimates} - set(self.dropped_sources):
                return False  # every neighbour it would rejoin from is left out: catch up step by step
            missed, self.rejoins_after_pause = due - 1 - self.k, self.rejoins_after_pause + 1
            self.catch_up_steps += missed
            self.rejoin_now(due, self.inbox.realtime_inputs(due), f"{missed} steps behind after a pause")
            self.step_wall.append(time.monotonic())
            self.done = self.k >= self.steps
            return True
        now = time.monotonic()
        if self._behind_since_due is None:
            self._behind_since_due = (due, now)  # first found behind: its inputs may be on their way
        first_due, since = self._behind_since_due
        # the rest of that tick; not longer (the last tick's due step repeats, as the clock stops there)
        return first_due == due and now - since < self.dt

    def _run_to(self, target: int) -> None:
        """realtime: compute and publish the steps after k up to target, on the latest inputs."""
        host, inbox = self.host, self.inbox
        while self.k < target:
            k = self.k + 1
            self.faults.check(k)
            self.drop_stale(k)
            host.compute(k, inbox.realtime_inputs(k))
            self.publishing_step = k
            host.publish_step(k)
            host.publish_diagnostics(k)
            self.k = k
