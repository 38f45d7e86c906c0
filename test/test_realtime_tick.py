"""The realtime tick of a process's nodes (mission_node.tick_process and MissionNode.tick),
on stand-ins with MissionNode's own tick: catch-up order and what a tick counts."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy", reason="the ROS 2 Python client (ros-jazzy-rclpy wheels) is not installed")

from uav_sim.ros.mission_node import MissionNode, tick_process  # noqa: E402


class Stand:
    """The state MissionNode.tick reads and writes, with a compute that logs (name, step)."""

    tick = MissionNode.tick

    def __init__(self, name: str, log: list, k: int = 0, steps: int = 100):
        self.name, self.log, self.k, self.steps = name, log, k, steps
        self.done = False
        self._delayed = ()
        self.rejoin_state = None
        self.catch_up_steps = self.spare_ticks = 0
        self.step_wall: list[float] = []
        self._latest: dict = {}
        self._before: dict = {}

    def _check_fault(self, k): pass
    def _drop_stale(self, k): pass
    def _diagnostics(self, k): pass
    def publish_step(self, k): pass

    def compute(self, k, inputs):
        self.log.append((self.name, k))


def test_a_late_tick_runs_the_missed_steps_one_at_a_time_for_every_node():
    log: list = []
    nodes = [Stand(n, log, k=3) for n in "abc"]
    tick_process(nodes, 6)  # steps 4 and 5 are late, 6 is due
    assert log == [(n, k) for k in (4, 5, 6) for n in "abc"]
    assert [n.k for n in nodes] == [6, 6, 6]
    assert [n.catch_up_steps for n in nodes] == [2, 2, 2]  # missed periods: the late steps
    assert [len(n.step_wall) for n in nodes] == [1, 1, 1]  # one period a tick (jitter statistics)


def test_a_tick_on_time_steps_once_and_a_tick_with_nothing_due_is_a_spare():
    log: list = []
    nodes = [Stand(n, log, k=3) for n in "ab"]
    tick_process(nodes, 4)
    tick_process(nodes, 4)  # an early timer call: nothing is published before its step is due
    assert log == [("a", 4), ("b", 4)]
    assert [(n.catch_up_steps, n.spare_ticks) for n in nodes] == [(0, 1), (0, 1)]


def test_a_finished_node_is_left_alone_and_the_last_step_ends_the_mission():
    log: list = []
    done = Stand("a", log, k=10, steps=10)
    done.done = True
    late = Stand("b", log, k=8, steps=10)
    tick_process([done, late], 12)  # the wall clock is past the end: step 10 is the last
    assert log == [("b", 9), ("b", 10)]
    assert late.done and late.catch_up_steps == 1
