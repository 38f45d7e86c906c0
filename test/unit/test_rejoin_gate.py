"""A respawned node's rejoin on evidence (ros.launch.rejoin), without ROS: the orchestrator lets
the clock go on only when every live worker says its endpoints matched the newcomer, and a
worker says so only when each endpoint on the newcomer's topics made one more match since it
was ready (a count cannot tell: the killed process's subscriptions stay matched for their lease)."""

from __future__ import annotations

from dataclasses import dataclass, field

from conftest import PAPER
from uav_sim.config.options import MissionOptions
from uav_sim.config.scenario import load_scenario
from uav_sim.core.faults import Fault
from uav_sim.ros.launch.protocol import Command, Event, command_line, parse_command
from uav_sim.ros.launch.rejoin import MatchBook, RejoinGate, match_args, parse_match_args, rejoin_topics


@dataclass
class FakeWorker:
    name: str
    nodes: list[str]
    ready: bool = True
    faulted: bool = False
    respawn_of: str | None = None
    standby_of: str | None = None
    sent: list[tuple] = field(default_factory=list)

    def send(self, command: Command, *args: object) -> None:
        self.sent.append((command, *args))


def mission_with_workers(tmp_path):
    """A lockstep Mission of the paper scenario, its workers replaced by stand-ins (nothing started)."""
    from uav_sim.ros.launch.orchestrator import Mission

    s = load_scenario(PAPER)
    m = Mission(s, MissionOptions(config=str(PAPER), mode="lockstep", bag=str(tmp_path / "bag"), respawn=True,
                                  nodes_per_process=1), faults=[Fault("kill", "uav_4", 600)])
    clock = FakeWorker("clock", ["clock"])
    others = [FakeWorker(f"uav_{i}", [f"uav_{i}"]) for i in (1, 2, 3, 5, 6)]
    dead = FakeWorker("uav_4", ["uav_4"], faulted=True)
    recorder = FakeWorker("recorder", ["recorder"])
    standby = FakeWorker("uav_4 (standby)", ["uav_4"], standby_of="uav_4")
    m.workers = [clock, *others, dead, recorder, standby]
    return m, clock, [clock, *others, recorder], dead, standby


def rejoined(clock: FakeWorker) -> list[tuple]:
    return [c for c in clock.sent if c[0] is Command.REJOINED]


def test_the_clock_hears_rejoined_as_soon_as_the_standby_took_over_with_nobody_asked(tmp_path):
    """The standby's endpoints matched everyone's before the mission started (every node counts its
    subscriptions among its planned ones), so no worker is asked to match it again."""
    m, clock, live, dead, standby = mission_with_workers(tmp_path)
    m._handle(standby, {"event": Event.READY.value, "nodes": ["uav_4"]})  # at the start: nothing to release
    assert rejoined(clock) == [] and standby.ready
    m._handle(standby, {"event": Event.TOOK_OVER.value, "node": "uav_4", "step": 599})
    assert rejoined(clock) == [(Command.REJOINED, "uav_4")] and standby.respawn_of == "uav_4"
    assert not any(c[0] is Command.MATCH for w in [*live, dead, standby] for c in w.sent)
    respawn = next(e for e in m.fault_log if e["fault"] == "respawn")
    assert respawn["state_step"] == 599 and respawn["rejoin_step"] == 700 and respawn["worker"] == standby.name
    assert "unmatched" not in next(e for e in m.fault_log if e["fault"] == "rejoin")


def test_the_kill_of_a_uav_asks_its_standby_to_take_over_from_the_state_before_the_kill(tmp_path):
    import signal

    m, _, live, _, standby = mission_with_workers(tmp_path)
    primary = FakeWorker("uav_4", ["uav_4"])
    primary.proc = type("Killed", (), {"wait": staticmethod(lambda: -signal.SIGKILL)})()
    m.workers.append(primary)
    m._on_exit(primary)
    assert primary.faulted and standby.sent == [(Command.TAKEOVER, 599)]
    recorder = next(w for w in live if w.name == "recorder")
    assert recorder.sent == [(Command.LOST, "uav_4")]
    assert [e["fault"] for e in m.fault_log] == ["kill"]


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
