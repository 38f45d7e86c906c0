"""A respawn's warm standby (core.step_rules: standby, take_over), without ROS: it hears its
inputs from the start, publishes and computes nothing, keeps only what a rejoin can read, and
once it takes over rejoins exactly as a respawned node does; one never needed ends with the mission."""

from __future__ import annotations

import time

from test_step_rules import DT, A, B, clock, heard, msg, node

from uav_sim.core.process_tick import tick_steps
from uav_sim.core.step_rules import STALE_STEPS


def standby(mode: str = "lockstep", steps: int = 20, rejoin_at: int = 5):
    rules, host = node(mode, steps=steps, rejoin_at={"uav_1": rejoin_at})
    rules.standby = True
    return rules, host


def test_a_lockstep_standby_steps_nothing_and_keeps_only_the_inputs_its_rejoin_reads():
    rules, host = standby(rejoin_at=8)
    for k in range(7):
        clock(rules, k)
        rules.accept(A, msg(k), 0)
        rules.accept(B, msg(k), 0)
    assert host.log == [] and rules.k == -1  # no step 0, no compute, no publish
    assert rules.received == {A: 7, B: 7} and not rules.rejected  # heard and checked like any input
    assert min(rules.inbox.boxes[A]) == 5 and max(rules.inbox.boxes[A]) == 6  # older steps forgotten


def test_a_lockstep_standby_that_takes_over_rejoins_at_its_step_as_a_respawned_node():
    rules, host = standby(rejoin_at=8)
    for k in range(8):
        clock(rules, k)
        rules.accept(A, msg(k), 0)
        rules.accept(B, msg(k), 0)
    rules.take_over("last state")
    assert rules.k == -1 and rules.newest_possible_step() == 8  # the clock holds at the rejoin step
    clock(rules, 8)
    assert host.log[0] == ("rejoin", 8, {A: 7, B: 7}, "last state") and rules.k == 8
    assert rules.source_events == [(8, "uav_1", "rejoined")] and rules.rejoined_wall is not None
    rules.accept(A, msg(8), 0)
    rules.accept(B, msg(8), 0)
    clock(rules, 9)
    assert host.calls("compute") == [("compute", 9, {A: 8, B: 8})]  # and on as any node


def test_a_lockstep_standby_never_needed_is_done_with_the_mission_and_published_nothing():
    rules, host = standby(steps=10)
    for k in range(11):
        clock(rules, k)
        assert rules.done is (k >= 10)
    assert host.calls("publish", "compute", "rejoin") == []


def test_a_realtime_standby_publishes_no_step_0_and_no_tick_until_it_takes_over():
    rules, host = standby("realtime", rejoin_at=5)
    rules.start_realtime(time.time() - 7 * DT)
    heard(rules, A, 6)
    heard(rules, B, 6)
    rules.tick()
    assert host.log == [] and rules.k == -1
    assert tick_steps([rules], 7) == range(7, 8)  # standing by: no catch-up for it
    rules.take_over("last state")
    rules.tick(7, 7)
    assert host.log[0] == ("rejoin", 7, {A: 6, B: 6}, "last state") and rules.k == 7 and not rules.standby


def test_a_realtime_standby_never_needed_leaves_when_the_mission_is_over():
    rules, host = standby("realtime", steps=20)
    rules.start_realtime(time.time() - (20 + STALE_STEPS + 5) * DT)
    rules.tick()
    assert rules.done and host.calls("publish", "compute", "rejoin") == []
    assert host.calls("warn") == [("warn", "a standby, and never needed: out of the mission")]
