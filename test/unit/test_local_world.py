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


def test_a_long_late_estimate_follows_its_acceleration_only_briefly():
    """A consensus message 150 steps late (a node resumed after a pause) is moved along its rate,
    with its acceleration for ACCEL_HORIZON_S only: 8 m/s^2 over the whole 1.5 s would put it 9 m
    off and add 12 m/s to its rate. Within the horizon (a message newer than k-1), the exact
    quadratic step."""
    from uav_sim.core.local_world import ACCEL_HORIZON_S

    s = load_scenario(LINE3)
    w = uav_wiring(s, 0)
    world, group = LocalWorld(s, w), uav_group(s, w)
    row = w.row_of(1)
    xi, dxi, ddxi = np.zeros(6), np.full(6, 1.0), np.full(6, 8.0)
    world.fill(301, group, {"/uav_2/consensus": (150, (xi, dxi, ddxi))})
    h, ha = 150 * s.dt, ACCEL_HORIZON_S
    np.testing.assert_allclose(world.dxi[row], dxi + ha * ddxi)
    np.testing.assert_allclose(world.xi[row], h * dxi + (ha * h - 0.5 * ha * ha) * ddxi)
    assert np.all(world.xi[row] < h * dxi[0] + 1.5) and np.all(world.dxi[row] < 2.0)
    world.fill(301, group, {"/uav_2/consensus": (305, (xi, dxi, ddxi))})  # 5 steps ahead: moved back
    h = -5 * s.dt
    assert abs(h) <= ACCEL_HORIZON_S
    np.testing.assert_array_equal(world.xi[row], xi + h * dxi + 0.5 * h * h * ddxi)
    np.testing.assert_array_equal(world.dxi[row], dxi + h * ddxi)
