"""A respawned node's rejoin (ros.launch.rejoin, the orchestrator's side), without ROS: a kill asks
the UAV's warm standby to take over, and once it has, the clock hears REJOINED."""

from __future__ import annotations

from dataclasses import dataclass, field

from conftest import PAPER
from uav_sim.config.options import MissionOptions
from uav_sim.config.scenario import load_scenario
from uav_sim.core.faults import Fault
from uav_sim.ros.launch.protocol import Command, Event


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
    assert [c for w in [*live, dead, standby] for c in w.sent] == [(Command.REJOINED, "uav_4")]  # nobody else asked
    respawn = next(e for e in m.fault_log if e["fault"] == "respawn")
    assert respawn["state_step"] == 599 and respawn["rejoin_step"] == 700 and respawn["worker"] == standby.name
    assert next(e for e in m.fault_log if e["fault"] == "rejoin")["worker"] == standby.name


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


def test_a_slow_mission_that_still_records_is_waited_for_and_a_silent_one_times_out(tmp_path, monkeypatch):
    """lockstep under heavy loss runs slower than the time limit allows; while the recorder's counts
    still grow the orchestrator waits, and STALL_TIMEOUT_S after their last rise it gives up."""
    import time

    import pytest

    from uav_sim.ros.launch import orchestrator

    monkeypatch.setattr(orchestrator, "STALL_TIMEOUT_S", 0.3)
    m, *_ = mission_with_workers(tmp_path)
    t0 = time.monotonic()
    count = {"n": 0}

    def growing() -> int:
        count["n"] += 1
        return count["n"] if time.monotonic() - t0 < 0.8 else 10**6  # grows for 0.8 s, then once more, then stays

    done = lambda: time.monotonic() - t0 > 0.9  # noqa: E731
    m._wait(done, 0.1, "the mission", progress=growing)  # 0.1 s limit, 0.9 s of progress: no timeout
    t1 = time.monotonic()
    with pytest.raises(orchestrator.MissionError, match="waiting for the mission"):
        m._wait(lambda: False, 0.1, "the mission", progress=lambda: 5)  # never grows: the limit holds
    assert time.monotonic() - t1 < 0.3 + 1.0
