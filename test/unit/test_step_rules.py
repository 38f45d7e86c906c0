"""The step rules of a mission node (core.step_rules, core.inbox), without ROS: the lockstep
inbox and advance, the step check, drop, restore and rejoin, the realtime latest-value rules,
faults and the receive delay."""

from __future__ import annotations

import time

import pytest

from uav_sim.core.inbox import Inbox, realtime_inputs
from uav_sim.core.process_tick import tick_all, tick_steps
from uav_sim.core.step_rules import STALE_STEPS, DelayLine, Faults, StepRules

DT, DT_NS = 0.01, 10_000_000
A, B = "/uav_2/state", "/uav_3/state"  # the inputs of uav_1, from uav_2 and uav_3


class Host:
    """A node's side of the rules (core.step_rules.StepHost): every call, in order."""

    def __init__(self):
        self.log: list = []
        self.rules: StepRules | None = None

    def compute(self, k, inputs):
        self.log.append(("compute", k, {t: s for t, (s, _) in inputs.items()}))

    def publish_step(self, k):
        self.log.append(("publish", k))

    def publish_diagnostics(self, k):
        pass

    def rejoin(self, k, inputs):
        self.log.append(("rejoin", k, {t: s for t, (s, _) in inputs.items()}, self.rules.rejoin_state))

    def on_sources_dropped(self, nodes):
        self.log.append(("dropped", set(nodes)))

    def on_sources_restored(self, nodes):
        self.log.append(("restored", set(nodes)))

    def warn(self, text):
        self.log.append(("warn", text))

    def calls(self, *kinds: str) -> list:
        return [e for e in self.log if e[0] in kinds]


class Ages:
    def __init__(self):
        self.us: dict = {}

    def mark(self, topic, step, us_after_due):
        self.us.setdefault(topic, {}).setdefault(step, us_after_due)


def node(mode: str = "lockstep", steps: int = 20, name: str = "uav_1", rejoin_at: dict | None = None,
         delay: DelayLine | None = None) -> tuple[StepRules, Host]:
    host = Host()
    rules = host.rules = StepRules(host, name, mode=mode, steps=steps, dt=DT, dt_ns=DT_NS, received_log=Ages(),
                                   rejoin_at=rejoin_at, delay=delay)
    rules.add_input(A, "uav_2")
    rules.add_input(B, "uav_3")
    return rules, host


def msg(step: int, payload=None, reason: str | None = None) -> tuple:
    return step, payload, reason


def clock(rules: StepRules, k: int) -> None:
    rules.on_clock(k * DT_NS)


def lockstep_to(rules: StepRules, k: int, topics=(A, B)) -> None:
    """Clock and every input in lockstep up to step k (the node publishes 0..k)."""
    clock(rules, 0)
    for s in range(1, k + 1):
        clock(rules, s)
        for t in topics:
            rules.accept(t, msg(s - 1), 0)


# --- lockstep: inbox and advance ---------------------------------------------------------
def test_step_0_is_published_on_the_first_clock_and_step_k_waits_for_the_clock_and_every_input():
    rules, host = node()
    clock(rules, 0)
    assert host.calls("publish", "compute") == [("publish", 0)] and rules.k == 0
    rules.accept(A, msg(0), 0)
    rules.accept(B, msg(0), 0)
    assert rules.k == 0  # the inputs of step 1 are here, the clock is not
    clock(rules, 1)
    assert host.calls("compute")[-1] == ("compute", 1, {A: 0, B: 0}) and rules.k == 1


def test_messages_in_any_order_wait_in_the_inbox_until_the_step_has_them_all():
    rules, host = node()
    clock(rules, 0)
    clock(rules, 1)
    rules.accept(A, msg(0), 0)
    rules.accept(B, msg(1), 0)  # step 1's message before step 0's: kept for step 2
    assert rules.k == 0
    rules.accept(B, msg(0), 0)
    assert rules.k == 1
    clock(rules, 2)
    assert rules.k == 1  # A's step 1 is missing
    rules.accept(A, msg(1), 0)
    assert host.calls("compute") == [("compute", 1, {A: 0, B: 0}), ("compute", 2, {A: 1, B: 1})]
    assert all(min(box, default=2) >= 2 for box in rules.inbox.boxes.values())  # used messages are forgotten


def test_a_clock_ahead_runs_every_step_the_inbox_allows_and_the_last_step_ends_the_mission():
    rules, host = node(steps=3)
    clock(rules, 0)
    for s in (0, 1):
        rules.accept(A, msg(s), 0)
        rules.accept(B, msg(s), 0)
    clock(rules, 3)
    assert [e[1] for e in host.calls("compute")] == [1, 2] and not rules.done
    rules.accept(A, msg(2), 0)
    rules.accept(B, msg(2), 0)
    assert [e[1] for e in host.calls("compute")] == [1, 2, 3] and rules.done
    clock(rules, 4)
    rules.accept(A, msg(3), 0)
    rules.accept(B, msg(3), 0)
    assert rules.k == 3 and len(host.calls("compute")) == 3


def test_a_message_beyond_the_clock_or_found_invalid_is_rejected_and_counted_not_kept():
    rules, host = node()
    clock(rules, 0)
    rules.accept(A, msg(1), 0)  # one past the clock: may be here already
    rules.accept(A, msg(2), 0)  # two past: cannot be
    rules.accept(B, msg(0, reason="unexpected_sender"), 0)
    assert dict(rules.received) == {A: 1}
    assert {t: dict(r) for t, r in rules.rejected.items()} == {A: {"future_step": 1}, B: {"unexpected_sender": 1}}
    assert 2 not in rules.inbox.boxes[A] and 0 not in rules.inbox.boxes[B]


# --- lockstep: drop, restore, rejoin -----------------------------------------------------
def test_a_dropped_neighbour_is_no_longer_waited_for_and_its_messages_are_parked():
    rules, host = node()
    lockstep_to(rules, 3)
    clock(rules, 4)
    rules.accept(A, msg(3), 0)
    assert rules.k == 3  # waiting for uav_3
    rules.drop(4, {"uav_3", "uav_9", "uav_1"})  # uav_9 is no neighbour; uav_1 is this node
    assert rules.k == 4 and host.calls("compute")[-1] == ("compute", 4, {A: 3})
    assert rules.dropped_sources == {"uav_3": 4, "uav_9": 4}
    assert rules.source_events == [(4, "uav_3", "dropped")]
    assert host.calls("dropped") == [("dropped", {"uav_3"})]
    rules.accept(B, msg(3), 0)  # late, and after it: kept aside, not waited for
    rules.accept(B, msg(4), 0)
    assert rules.inbox.parked[B] == {3: None, 4: None} and B not in rules.inbox.boxes
    clock(rules, 5)
    rules.accept(A, msg(4), 0)
    assert host.calls("compute")[-1] == ("compute", 5, {A: 4})
    rules.drop(5, {"uav_3"})  # said again: nothing new
    assert rules.dropped_sources["uav_3"] == 4 and len(host.calls("dropped")) == 1


def test_a_drop_of_no_neighbour_is_recorded_and_steps_nothing():
    rules, host = node()
    lockstep_to(rules, 2)
    rules.drop(2, {"uav_7"})
    assert rules.dropped_sources == {"uav_7": 2} and rules.source_events == [] and host.calls("dropped") == []


def test_a_respawned_neighbour_is_an_input_again_from_the_step_after_its_rejoin_step_once():
    rules, host = node(rejoin_at={"uav_3": 4})
    lockstep_to(rules, 2)
    rules.drop(2, {"uav_3"})
    for s in range(3, 7):
        rules.accept(A, msg(s - 1), 0)
        if s - 1 >= 3:
            rules.accept(B, msg(s - 1), 0)  # the respawned uav_3 publishes from step 3 on (parked)
        clock(rules, s)
        if s == 4:
            assert rules.inbox.parked[B] == {3: None}
    computed = {e[1]: e[2] for e in host.calls("compute")}
    assert computed[4] == {A: 3} and computed[5] == {A: 4, B: 4} and computed[6] == {A: 5, B: 5}
    assert rules.source_events == [(2, "uav_3", "dropped"), (5, "uav_3", "restored")]
    assert host.calls("restored") == [("restored", {"uav_3"})] and "uav_3" not in rules.dropped_sources
    assert B not in rules.inbox.parked
    rules.drop(7, {"uav_3"})  # fails again: stays out
    for s in range(7, 10):
        clock(rules, s)
        rules.accept(A, msg(s - 1), 0)
    assert rules.k == 9 and "uav_3" in rules.dropped_sources and len(host.calls("restored")) == 1


def test_a_restarted_node_rejoins_at_its_step_from_its_neighbours_inputs():
    rules, host = node(rejoin_at={"uav_1": 5})
    rules.rejoin_state = "last state"
    assert rules.newest_possible_step() == 5  # the clock holds everyone at the rejoin step
    clock(rules, 3)
    rules.accept(A, msg(4), 0)
    rules.accept(B, msg(4), 0)
    assert rules.k == -1 and host.log == []  # the clock has not reached step 5
    clock(rules, 5)
    assert host.log[0] == ("rejoin", 5, {A: 4, B: 4}, "last state")
    assert host.calls("publish") == [("publish", 5)] and rules.k == 5 and rules.rejoin_state is None
    assert rules.source_events == [(5, "uav_1", "rejoined")] and rules.inbox.boxes == {A: {}, B: {}}
    assert rules.newest_possible_step() == 6


# --- faults and the receive delay -------------------------------------------------------
class Killed(Exception):
    """The injected kill, in a test: nothing after it runs, as after SIGKILL."""


def test_faults_act_before_their_step_is_computed_and_a_pause_once():
    rules, host = node()

    def kill():
        raise Killed
    rules.faults = Faults(kill)
    rules.faults.kill_at_step = 3
    rules.faults.pause_at = (1, 0.25, lambda s: host.log.append(("paused", s)))
    lockstep_to(rules, 2)
    with pytest.raises(Killed):
        lockstep_to(rules, 3)
    order = [e for e in host.log if e[0] in ("paused", "compute")]
    assert order == [("paused", 0.25), ("compute", 1, {A: 0, B: 0}), ("compute", 2, {A: 1, B: 1})]
    assert rules.k == 2 and rules.faults.pause_at is None


def test_a_realtime_fault_acts_before_its_step_too():
    rules, host = realtime_at()

    def kill():
        raise Killed
    rules.faults = Faults(kill)
    rules.faults.kill_at_step = 3
    with pytest.raises(Killed):
        tick_all([rules], 4)
    assert rules.k == 2 and [e[1] for e in host.calls("compute")] == [1, 2]


def test_the_delay_line_hands_messages_over_in_order_once_their_delay_is_over():
    now = [0.0]
    out: list = []
    line = DelayLine(0.05, lambda topic, m: out.append((topic, m)), clock=lambda: now[0])
    line.hold(A, b"1")
    now[0] = 0.02
    line.hold(B, b"2")
    line.release()
    assert out == []
    now[0] = 0.05
    line.release()
    assert out == [(A, b"1")]
    now[0] = 0.08
    line.release()
    assert out == [(A, b"1"), (B, b"2")] and not line.queue


def test_a_realtime_tick_first_hands_over_the_delayed_messages():
    now = [0.0]
    line = DelayLine(0.05, lambda topic, m: rules.accept(topic, msg(m), rules.t0_wall_ns), clock=lambda: now[0])
    rules, host = node("realtime", delay=line)
    rules.start_realtime(time.time())
    line.hold(A, 0)
    now[0] = 0.06
    rules.tick(1, 1)
    assert host.calls("compute") == [("compute", 1, {A: 0})]


# --- realtime ---------------------------------------------------------------------------
def realtime_at(steps: int = 200) -> tuple[StepRules, Host]:
    rules, host = node("realtime", steps=steps)
    rules.start_realtime(time.time())
    return rules, host


def heard(rules: StepRules, topic: str, step: int, at: int | None = None, late_us: int = 0) -> None:
    """A message of `step` arriving `late_us` after step `at` (default: step) was due."""
    rules.accept(topic, msg(step), rules.t0_wall_ns + (step if at is None else at) * DT_NS + late_us * 1000)


def test_realtime_before_the_start_only_the_first_steps_can_arrive():
    rules, _ = node("realtime")
    rules.accept(A, msg(2), 0)
    rules.accept(A, msg(3), 0)
    assert dict(rules.received) == {A: 1} and dict(rules.rejected[A]) == {"future_step": 1}


def test_realtime_a_message_two_steps_beyond_the_wall_clock_is_the_newest_possible():
    rules, _ = realtime_at()
    heard(rules, A, 12, at=10)
    heard(rules, A, 13, at=10)
    assert rules.inbox.latest[A][0] == 12 and dict(rules.rejected[A]) == {"future_step": 1}


def test_realtime_marks_each_message_age_at_arrival():
    rules, _ = realtime_at()
    heard(rules, A, 7, late_us=1500)
    assert rules.received_log.us == {A: {7: 1500}}


def test_realtime_steps_with_the_latest_value_or_the_one_it_replaced_if_the_latest_is_already_of_this_step():
    rules, host = realtime_at()
    heard(rules, A, 0)
    heard(rules, B, 0)
    heard(rules, A, 1)  # uav_2 stepped first this tick
    rules.tick(1, 1)
    assert host.calls("compute") == [("compute", 1, {A: 0, B: 0})]
    heard(rules, A, 2)
    rules.tick(2, 2)
    assert host.calls("compute")[-1] == ("compute", 2, {A: 1, B: 0})


def test_realtime_a_stale_neighbour_that_publishes_again_is_restored_at_once():
    rules, host = realtime_at()
    for k in range(1, STALE_STEPS + 3):
        heard(rules, A, k - 1)
        rules.tick(k, k)
    assert rules.dropped_sources == {"uav_3": STALE_STEPS + 1}
    k = rules.k
    heard(rules, B, k - STALE_STEPS - 1, at=k)  # a stray old message: still stale
    assert "uav_3" in rules.dropped_sources
    heard(rules, B, k - STALE_STEPS, at=k)  # as old as a live neighbour's can be: back
    assert rules.dropped_sources == {} and host.calls("restored") == [("restored", {"uav_3"})]
    assert rules.source_events[-1] == (k - STALE_STEPS, "uav_3", "restored")
    heard(rules, A, k)
    rules.tick(k + 1, k + 1)  # looked at again at once: silent since, it is stale again
    assert rules.dropped_sources == {"uav_3": k + 1}


def test_realtime_a_restarted_node_rejoins_once_due_at_its_step_with_every_input_heard():
    rules, host = node("realtime", rejoin_at={"uav_1": 5})
    rules.rejoin_state = "last state"
    rules.start_realtime(time.time())
    assert host.log == [] and rules.k == -1  # no step 0
    assert tick_steps([rules], 3) == range(3, 4)  # waiting to rejoin: no catch-up for it
    heard(rules, A, 4)
    rules.tick(5, 5)
    assert rules.k == -1  # uav_3 not heard yet
    heard(rules, B, 5)
    rules.tick(5, 6)
    assert rules.k == -1  # a late step: the rejoin waits for the due one
    rules.tick(6, 6)
    assert host.log[0] == ("rejoin", 6, {A: 4, B: 5}, "last state") and rules.k == 6 and rules.rejoin_state is None
    assert rules.source_events == [(6, "uav_1", "rejoined")]


@pytest.mark.parametrize("after_end, out", [(STALE_STEPS - 5, False), (STALE_STEPS + 5, True)])
def test_realtime_a_restarted_node_not_up_when_the_mission_is_over_leaves_it(after_end, out):
    rules, host = node("realtime", steps=20, rejoin_at={"uav_1": 5})
    rules.rejoin_state = "last state"
    rules.start_realtime(time.time() - (20 + after_end) * DT)
    heard(rules, A, 19)  # uav_3 never heard: it cannot rejoin
    rules.tick()
    assert rules.done is out and rules.k == -1 and not host.calls("rejoin", "publish")
    assert (rules.rejoin_state is None) is out
    assert [e[1] for e in host.calls("warn") if "mission ended" in e[1]] == (
        ["restarted, and the mission ended before it could rejoin (every input heard: False): out of the mission"]
        if out else [])


def test_the_due_step_follows_the_wall_clock_from_t0():
    # steps of a second: a loaded machine cannot blur the step
    rules = StepRules(Host(), "uav_1", mode="realtime", steps=10, dt=1.0, dt_ns=10 ** 9, received_log=Ages())
    rules.start_realtime(time.time() - 3.5)
    assert rules.due_step() == 3
    rules.start_realtime(time.time() - 30)
    assert rules.due_step() == 10  # never past the last step


def test_tick_steps_start_at_the_least_advanced_node_still_stepping():
    ahead, _ = realtime_at()
    behind, _ = realtime_at()
    done, _ = realtime_at(steps=3)
    tick_all([ahead, done], 4)
    assert (ahead.k, done.done) == (4, True)
    assert tick_steps([ahead, behind, done], 6) == range(1, 7)
    assert tick_steps([ahead, done], 6) == range(5, 7)
    assert tick_steps([done], 6) == range(6, 7)


# --- the inbox on its own ---------------------------------------------------------------
def test_realtime_inputs_takes_the_replaced_message_only_if_it_is_older_than_the_step():
    latest = {"/a": (10, "a10"), "/b": (10, "b10"), "/c": (9, "c9")}
    before = {"/a": (9, "a9"), "/b": (10, "b10-dup")}
    assert realtime_inputs(10, latest, before) == {"/a": (9, "a9"), "/b": (10, "b10"), "/c": (9, "c9")}


def test_an_input_is_stale_once_its_newest_message_is_more_than_stale_steps_old():
    box = Inbox()
    box.add(A, "uav_2")
    box.add(B, "uav_3")
    box.put_latest(A, 10, None)
    box.put_latest(B, 10, None)
    assert box.stale(10 + STALE_STEPS, set()) == set()
    assert box.stale(10 + STALE_STEPS + 1, {"uav_3"}) == {"uav_2"}  # a dropped one is not stale again
    assert box.stale_check_at == 10 + 2 * (STALE_STEPS + 1)  # none left to watch: the next look is that far


def test_the_stale_check_is_skipped_until_the_oldest_input_can_be_stale():
    box = Inbox()
    box.add(A, "uav_2")
    box.put_latest(A, 10, None)
    assert box.stale(20, set()) == set() and box.stale_check_at == 10 + STALE_STEPS + 1
    box.latest.clear()  # ignored until then: a check that looked would now find A stale
    assert box.stale(10 + STALE_STEPS, set()) == set()
    assert box.stale(10 + STALE_STEPS + 1, set()) == {"uav_2"}
