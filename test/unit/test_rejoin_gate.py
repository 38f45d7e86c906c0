"""A respawned node's rejoin on evidence (ros.launch.rejoin), without ROS: the orchestrator lets
the clock go on only when every live worker says its endpoints matched the newcomer, and a
worker says so only when each endpoint on the newcomer's topics made one more match since it
was ready (a count cannot tell: the killed process's subscriptions stay matched for their lease)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from conftest import PAPER
from uav_sim.config.options import MissionOptions
from uav_sim.config.scenario import load_scenario
from uav_sim.ros.launch.protocol import Command, Event, command_line, parse_command
from uav_sim.ros.launch.rejoin import MatchBook, RejoinGate, match_args, parse_match_args, rejoin_topics


@dataclass
class FakeWorker:
    name: str
    nodes: list[str]
    ready: bool = True
    faulted: bool = False
    respawn_of: str | None = None
    sent: list[tuple] = field(default_factory=list)

    def send(self, command: Command, *args: object) -> None:
        self.sent.append((command, *args))


def mission_with_workers(tmp_path):
    """A lockstep Mission of the paper scenario, its workers replaced by stand-ins (nothing started)."""
    from uav_sim.ros.launch.orchestrator import Mission

    s = load_scenario(PAPER)
    m = Mission(s, MissionOptions(config=str(PAPER), mode="lockstep", bag=str(tmp_path / "bag"), respawn=True,
                                  nodes_per_process=1))
    clock = FakeWorker("clock", ["clock"])
    others = [FakeWorker(f"uav_{i}", [f"uav_{i}"]) for i in (1, 2, 3, 5, 6)]
    dead = FakeWorker("uav_4", ["uav_4"], faulted=True)
    recorder = FakeWorker("recorder", ["recorder"])
    newcomer = FakeWorker("uav_4 (respawned)", ["uav_4"], respawn_of="uav_4")
    m.workers = [clock, *others, dead, recorder, newcomer]
    return m, clock, [clock, *others, recorder], dead, newcomer


def rejoined(clock: FakeWorker) -> list[tuple]:
    return [c for c in clock.sent if c[0] is Command.REJOINED]


def test_the_clock_hears_rejoined_only_when_every_live_worker_matched_the_newcomer(tmp_path):
    m, clock, live, dead, newcomer = mission_with_workers(tmp_path)
    m._handle(newcomer, {"event": Event.READY.value, "nodes": ["uav_4"]})
    time.sleep(1.3)  # longer than the fixed wait this replaces
    assert rejoined(clock) == []
    asked = [w for w in live if any(c[0] is Command.MATCH for c in w.sent)]
    assert asked == live and not dead.sent and not any(c[0] is Command.MATCH for c in newcomer.sent)
    for w in live[:-1]:
        m._handle(w, {"event": Event.MATCHED.value, "node": "uav_4"})
    assert rejoined(clock) == []  # the recorder has not answered
    m._handle(live[-1], {"event": Event.MATCHED.value, "node": "uav_4"})
    m._handle(live[-1], {"event": Event.MATCHED.value, "node": "uav_4"})  # a repeat changes nothing
    assert rejoined(clock) == [(Command.REJOINED, "uav_4")]
    entry = next(e for e in m.fault_log if e["fault"] == "rejoin")
    assert "unmatched" not in entry


def test_a_worker_that_never_answers_delays_the_rejoin_only_until_the_timeout(tmp_path):
    m, clock, live, _, newcomer = mission_with_workers(tmp_path)
    m.rejoining.timeout_s = 0.2
    m._handle(newcomer, {"event": Event.READY.value, "nodes": ["uav_4"]})
    for w in live[1:]:
        m._handle(w, {"event": Event.MATCHED.value, "node": "uav_4"})
    w, event = m.events.get(timeout=2.0)  # the timeout comes through the event queue
    m._handle(w, event)
    assert rejoined(clock) == [(Command.REJOINED, "uav_4")]
    assert next(e for e in m.fault_log if e["fault"] == "rejoin")["unmatched"] == ["clock"]


def test_match_command_round_trips_the_newcomers_topics():
    s = load_scenario(PAPER)
    ins, outs = rejoin_topics(s, "lockstep", "uav_4")
    assert "/clock" in ins and "/uav_4/state" in outs
    line = command_line(Command.MATCH, *match_args("uav_4", ins, outs))
    command, args = parse_command(line)
    assert command is Command.MATCH and parse_match_args(args) == ("uav_4", ins, outs)
    assert parse_match_args(["uav_4"]) is None
    assert parse_match_args(["uav_9", "-", "-"]) == ("uav_9", (), ())


def test_a_worker_answers_when_each_endpoint_made_one_more_match_not_on_counts():
    # uav_3 and uav_5 in one process: two subscriptions of /uav_4/state, one publisher of /uav_3/consensus
    ready = {("pub", "/uav_3/consensus", 0): 3, ("sub", "/uav_4/state", 0): 1, ("sub", "/uav_4/state", 1): 1,
             ("pub", "/uav_5/consensus", 0): 3, ("sub", "/clock", 0): 1}
    book = MatchBook(ready)
    assert book.answer(ready) == []  # nobody asked
    book.ask("uav_4", ins=("/uav_3/consensus", "/clock"), outs=("/uav_4/state",))
    book.ask("uav_4", ins=("/uav_3/consensus",), outs=())  # asked twice: counted once
    assert book.answer(ready) == []
    assert book.missing(ready) == ["pub /uav_3/consensus", "sub /uav_4/state", "sub /uav_4/state"]
    half = {**ready, ("pub", "/uav_3/consensus", 0): 4, ("sub", "/uav_4/state", 0): 2}
    assert book.answer(half) == [] and book.missing(half) == ["sub /uav_4/state"]
    full = {**half, ("sub", "/uav_4/state", 1): 2}
    assert book.answer(full) == ["uav_4"]
    assert book.answer(full) == []  # answered once


def test_a_gate_opens_on_the_last_answer_or_at_its_deadline_once():
    gate = RejoinGate("uav_4", ["a", "b"], now=0.0, timeout_s=5.0)
    assert gate.release(1.0) == (False, [])
    gate.answer("a")
    assert gate.release(6.0) == (True, ["b"])
    assert gate.release(7.0) == (False, [])
    empty = RejoinGate("uav_4", [], now=0.0)
    assert empty.release(0.0) == (True, [])
