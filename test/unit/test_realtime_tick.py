"""The realtime tick of a process's nodes (mission_node.tick_process and MissionNode.tick),
on stand-ins with MissionNode's own tick: catch-up order and what a tick counts."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy", reason="the ROS 2 Python client (ros-jazzy-rclpy wheels) is not installed")

from uav_sim.ros.nodes.mission_node import MissionNode, tick_process  # noqa: E402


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


class Listener:
    """The state MissionNode._drop_stale reads and writes, two inputs of two neighbours."""

    _drop_stale = MissionNode._drop_stale

    def __init__(self):
        self._senders = {"/uav_2/state": "uav_2", "/uav_3/state": "uav_3"}
        self._latest: dict = {}
        self.dropped_sources: dict = {}
        self.source_events: list = []
        self._stale_check_at = 0
        self.dropped_at: dict = {}

    def get_logger(self):
        import logging

        return logging.getLogger("listener")

    def on_sources_dropped(self, nodes):
        for n in nodes:
            self.dropped_at[n] = self.k

    def run(self, steps: int, heard) -> None:
        """Step 1..steps; heard(k) -> {topic: step} of the messages that arrived before step k."""
        for k in range(1, steps + 1):
            for topic, step in heard(k).items():
                old = self._latest.get(topic)
                if old is not None and step < old[0]:
                    self._stale_check_at = 0  # what MissionNode._handle_input does
                self._latest[topic] = (step, None)
            self.k = k
            self._drop_stale(k)


def test_a_silent_neighbour_is_left_out_at_the_step_it_goes_stale_and_not_before():
    from uav_sim.ros.nodes.mission_node import STALE_STEPS

    node = Listener()
    # uav_2 publishes every step; uav_3 goes silent after step 20
    node.run(120, lambda k: {"/uav_2/state": k - 1, **({"/uav_3/state": k - 1} if k - 1 <= 20 else {})})
    assert node.dropped_at == {"uav_3": 20 + STALE_STEPS + 1}  # the first k with k - 20 > STALE_STEPS
    assert node.source_events == [(20 + STALE_STEPS + 1, "uav_3", "dropped")]


def test_an_older_message_after_a_newer_one_is_looked_at_again():
    from uav_sim.ros.nodes.mission_node import STALE_STEPS

    node = Listener()
    # both publish every step up to 30; then uav_3's step-30 message is followed by a stray
    # one of step 5, and nothing more: stale STALE_STEPS after step 5, not after step 30
    def heard(k):
        out = {"/uav_2/state": k - 1}
        if k - 1 <= 30:
            out["/uav_3/state"] = k - 1
        elif k == 32:
            out["/uav_3/state"] = 5
        return out
    node.run(120, heard)
    assert node.dropped_at == {"uav_3": 5 + STALE_STEPS + 1}  # not 30 + STALE_STEPS + 1
