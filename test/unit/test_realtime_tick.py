"""The realtime tick of a process's nodes (core.step_rules.tick_all and StepRules.tick) and the
stale rule: catch-up order, what a tick counts, when a silent neighbour is left out. Pure: no ROS."""

from __future__ import annotations

import random
import time

import pytest

from uav_sim.core.process_tick import tick_all
from uav_sim.core.step_rules import STALE_STEPS, StepRules

DT, DT_NS = 0.01, 10_000_000


class Ages:
    """Where the rules mark each message's age at arrival (a StepLog without its numpy)."""

    def __init__(self):
        self.us: dict = {}

    def mark(self, topic, step, us_after_due):
        self.us.setdefault(topic, {}).setdefault(step, us_after_due)


class Host:
    """A node's side of the rules (core.step_rules.StepHost): logs (name, step) of each compute,
    and ("dropped", nodes) when neighbours are left out."""

    def __init__(self, name: str, log: list):
        self.name, self.log = name, log

    def compute(self, k, inputs):
        self.log.append((self.name, k))

    def on_sources_dropped(self, nodes):
        self.log.append(("dropped", set(nodes)))

    def publish_step(self, k): pass
    def publish_diagnostics(self, k): pass
    def rejoin(self, k, inputs): pass
    def on_sources_restored(self, nodes): pass
    def warn(self, text): pass


def realtime(name: str, log: list, steps: int = 100, inputs: dict | None = None) -> StepRules:
    """A realtime node `name` started now (step 0 published), with inputs {topic: owner}."""
    rules = StepRules(Host(name, log), name, mode="realtime", steps=steps, dt=DT, dt_ns=DT_NS,
                      received_log=Ages())
    for topic, owner in (inputs or {}).items():
        rules.add_input(topic, owner)
    rules.start_realtime(time.time())
    return rules


def on_time_to(nodes: list[StepRules], k: int) -> None:
    """Ticks on time, one a step, up to step k."""
    for step in range(1, k + 1):
        tick_all(nodes, step)


def test_a_late_tick_runs_the_missed_steps_one_at_a_time_for_every_node():
    log: list = []
    nodes = [realtime(n, log) for n in "abc"]
    on_time_to(nodes, 3)
    log.clear()
    periods = [len(n.step_wall) for n in nodes]
    tick_all(nodes, 6)  # steps 4 and 5 are late, 6 is due
    assert log == [(n, k) for k in (4, 5, 6) for n in "abc"]
    assert [n.k for n in nodes] == [6, 6, 6]
    assert [n.catch_up_steps for n in nodes] == [2, 2, 2]  # missed periods: the late steps
    assert [len(n.step_wall) - p for n, p in zip(nodes, periods, strict=True)] == [1, 1, 1]  # one period a tick


def test_a_tick_on_time_steps_once_and_a_tick_with_nothing_due_is_a_spare():
    log: list = []
    nodes = [realtime(n, log) for n in "ab"]
    on_time_to(nodes, 3)
    log.clear()
    tick_all(nodes, 4)
    tick_all(nodes, 4)  # an early timer call: nothing is published before its step is due
    assert log == [("a", 4), ("b", 4)]
    assert [(n.catch_up_steps, n.spare_ticks) for n in nodes] == [(0, 1), (0, 1)]


def test_a_finished_node_is_left_alone_and_the_last_step_ends_the_mission():
    log: list = []
    done = realtime("a", log, steps=10)
    late = realtime("b", log, steps=10)
    on_time_to([done], 10)
    on_time_to([late], 8)
    assert done.done and not late.done
    log.clear()
    tick_all([done, late], 12)  # the wall clock is past the end: step 10 is the last
    assert log == [("b", 9), ("b", 10)]
    assert late.done and late.catch_up_steps == 1
    assert done.k == 10 and done.catch_up_steps == 0


NEIGHBOURS = {"/uav_2/state": "uav_2", "/uav_3/state": "uav_3"}


def run(steps: int, heard) -> tuple[StepRules, list]:
    """A node with two neighbours, stepped 1..steps on time; heard(k) -> {topic: step} of the
    messages that arrive before step k. Returns the node and its log."""
    log: list = []
    node = realtime("uav_1", log, steps=steps, inputs=NEIGHBOURS)
    for k in range(1, steps + 1):
        for topic, step in heard(k).items():
            node.accept(topic, (step, None, None), node.t0_wall_ns + k * DT_NS - 1000)
        tick_all([node], k)
    return node, log


def dropped_at(log: list) -> dict[str, int]:
    """{node: the step it was left out from}: the compute right after its ("dropped", ...) entry."""
    out = {}
    for i, entry in enumerate(log):
        if entry[0] == "dropped":
            for n in entry[1]:
                out[n] = log[i + 1][1]
    return out


def test_a_silent_neighbour_is_left_out_at_the_step_it_goes_stale_and_not_before():
    # uav_2 publishes every step; uav_3 goes silent after step 20
    node, log = run(120, lambda k: {"/uav_2/state": k - 1, **({"/uav_3/state": k - 1} if k - 1 <= 20 else {})})
    assert dropped_at(log) == {"uav_3": 20 + STALE_STEPS + 1}  # the first k with k - 20 > STALE_STEPS
    assert node.source_events == [(20 + STALE_STEPS + 1, "uav_3", "dropped")]
    assert node.dropped_sources == {"uav_3": 20 + STALE_STEPS + 1}


def test_an_older_message_after_a_newer_one_is_looked_at_again():
    # both publish every step up to 30; then uav_3's step-30 message is followed by a stray
    # one of step 5, and nothing more: stale STALE_STEPS after step 5, not after step 30
    def heard(k):
        out = {"/uav_2/state": k - 1}
        if k - 1 <= 30:
            out["/uav_3/state"] = k - 1
        elif k == 32:
            out["/uav_3/state"] = 5
        return out
    node, log = run(120, heard)
    assert dropped_at(log) == {"uav_3": 5 + STALE_STEPS + 1}  # not 30 + STALE_STEPS + 1
    assert node.source_events == [(5 + STALE_STEPS + 1, "uav_3", "dropped")]


def every_step_rule(steps: int, arrivals: list[list[tuple[str, int]]], owner: dict[str, str]) -> list:
    """The stale rule checked at every step, no skipping: the source events it gives."""
    latest: dict[str, int] = {}
    dropped: dict[str, int] = {}
    events = []
    for k in range(1, steps + 1):
        for topic, step in arrivals[k]:
            latest[topic] = step
            if owner[topic] in dropped and step >= (k - 1) - STALE_STEPS:
                del dropped[owner[topic]]
                events.append((step, owner[topic], "restored"))
        stale = {owner[t] for t in owner if owner[t] not in dropped and k - latest.get(t, 0) > STALE_STEPS}
        for n in sorted(stale):
            dropped[n] = k
            events.append((k, n, "dropped"))
    return events


@pytest.mark.parametrize("seed", range(4))
def test_the_stale_rule_with_its_skips_gives_what_a_check_every_step_gives(seed):
    rng = random.Random(seed)
    owner = {f"/uav_{i}/state": f"uav_{i}" for i in (2, 3, 4)}
    steps = 1200
    talking = dict.fromkeys(owner, True)
    arrivals: list[list[tuple[str, int]]] = [[] for _ in range(steps + 1)]
    for k in range(1, steps + 1):
        for t in owner:
            if rng.random() < 0.02:
                talking[t] = not talking[t]  # silences of about 50 steps, around the stale limit
            if talking[t] and rng.random() < 0.9:
                arrivals[k].append((t, max(0, k - 1 - rng.randint(0, 2))))
            elif rng.random() < 0.01:  # a stray old message
                arrivals[k].append((t, max(0, k - 1 - rng.randint(0, 80))))
        rng.shuffle(arrivals[k])
    log: list = []
    node = realtime("uav_1", log, steps=steps, inputs=owner)
    for k in range(1, steps + 1):
        for topic, step in arrivals[k]:
            node.accept(topic, (step, None, None), node.t0_wall_ns + k * DT_NS - 1000)
        tick_all([node], k)
    expected = every_step_rule(steps, arrivals, owner)
    assert any(e[2] == "restored" for e in expected)  # the draw exercises drops and returns
    assert node.source_events == expected
