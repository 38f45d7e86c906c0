"""What a realtime node steps with (uav_sim.core.local_world.realtime_inputs)."""

from __future__ import annotations

import numpy as np

from conftest import LINE3
from uav_sim.config.scenario import load_scenario
from uav_sim.core.local_world import LocalWorld, realtime_inputs
from uav_sim.core.wiring import uav_group, uav_wiring


def test_the_latest_message_is_used_while_it_is_of_an_earlier_step():
    latest = {"/a": (9, "a9"), "/b": (7, "b7")}
    before = {"/a": (8, "a8"), "/b": (6, "b6")}
    assert realtime_inputs(10, latest, before) == latest


def test_a_message_of_this_step_gives_way_to_the_one_it_replaced():
    latest = {"/a": (10, "a10"), "/b": (9, "b9")}
    before = {"/a": (9, "a9"), "/b": (8, "b8")}
    assert realtime_inputs(10, latest, before) == {"/a": (9, "a9"), "/b": (9, "b9")}


def test_a_newer_message_stays_when_nothing_older_is_at_hand():
    latest = {"/a": (11, "a11"), "/b": (12, "b12")}
    before = {"/b": (10, "b10")}  # /a: its first message; /b: the one before is too new as well
    assert realtime_inputs(10, latest, before) == latest


def test_a_late_state_message_tells_the_safety_filter_its_age():
    """The filter inflates a stale neighbour by |v| times the age that fill() saw."""
    s = load_scenario(LINE3, ["safety.enabled=true", "safety.hear=all"])
    w = uav_wiring(s, 0)
    world, group = LocalWorld(s, w), uav_group(s, w)
    state = np.zeros(12)
    world.fill(20, group, {"/uav_3/state": (16, (state,)), "/uav_2/state": (19, (state,))})
    assert world.age[w.row_of(2)] == 3 * s.dt and world.age[w.row_of(1)] == 0.0
    world.fill(21, group, {"/uav_3/state": (22, (state,))})  # newer than k-1: not stale
    assert world.age[w.row_of(2)] == 0.0
