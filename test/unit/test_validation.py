"""Message validation: every reason a value is dropped, on hand-made values (pure)."""

from __future__ import annotations

import numpy as np
import pytest

from uav_msgs_py import validation as v
from uav_msgs_py.topics import DIAGNOSTICS, diagnostics_phase, diagnostics_step, expected_messages, expected_sender

GOOD_XI = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 0.3])


def test_valid_values_pass():
    assert v.check_vector(GOOD_XI, np.zeros(6), np.zeros(6)) is None
    assert v.check_extent(np.array([3.0, 0, 0, -3.0, 0, 0])) is None
    assert v.check_state(np.r_[GOOD_XI[:3], np.zeros(3), 0.1, -0.1, 3.0, np.zeros(3)]) is None


@pytest.mark.parametrize("bad, reason", [
    ((GOOD_XI[:5], np.zeros(6), np.zeros(6)), "wrong_size"),
    ((np.r_[GOOD_XI[:5], np.nan], np.zeros(6), np.zeros(6)), "non_finite"),
    ((GOOD_XI, np.r_[np.inf, np.zeros(5)], np.zeros(6)), "non_finite"),
    ((np.r_[2e4, GOOD_XI[1:]], np.zeros(6)  , np.zeros(6)), "out_of_bounds"),  # 20 km away
    ((GOOD_XI, np.r_[0, 0, 150.0, 0, 0, 0], np.zeros(6)), "out_of_bounds"),  # 150 m/s climb
    ((GOOD_XI, np.zeros(6), np.r_[0, 0, 0, 0, 0, 5e3]), "out_of_bounds"),
])
def test_bad_vectors_are_named(bad, reason):
    assert v.check_vector(*bad) == reason


def test_bad_extents_states_senders_and_steps():
    assert v.check_extent(np.r_[np.nan, np.zeros(5)]) == "non_finite"
    assert v.check_extent(np.r_[5e3, np.zeros(5)]) == "out_of_bounds"
    assert v.check_extent(np.zeros(5)) == "wrong_size"
    assert v.check_state(np.r_[np.zeros(6), 4.0, np.zeros(5)]) == "out_of_bounds"  # roll beyond pi
    assert v.check_state(np.zeros(11)) == "wrong_size"
    assert v.check_sender("uav_3", "uav_2") == "unexpected_sender" and v.check_sender("uav_2", "uav_2") is None
    assert v.check_step(12, 11) == "future_step" and v.check_step(11, 11) is None
    assert set(v.REASONS) >= {"wrong_size", "non_finite", "out_of_bounds", "unexpected_sender", "future_step"}


def test_topic_owners_and_diagnostic_counts():
    assert expected_sender("/uav_4/maxdist") == "uav_4" and expected_sender("/leader/reference") == "virtual_leader"
    # 7 mission nodes (6 UAVs + leader): the leader at k = 0, 100, ..., 1200, uav_i at
    # k = i, 100 + i, ..., 1100 + i and the last step
    assert expected_messages(DIAGNOSTICS, 1200, 6) == 7 * 13
    assert expected_messages(DIAGNOSTICS, 1250, 6) == 7 * 14  # and once more at the last step
    # 3 steps: the leader at 0 and 3, uav_1 and uav_2 at i and 3, uav_3 at 3 (its phase is the
    # last step), uav_4..6 only at the last
    assert expected_messages(DIAGNOSTICS, 3, 6) == 2 + 2 + 2 + 1 + 3
    for steps, n in [(1200, 6), (1250, 24), (7, 150), (0, 3)]:  # the count is what the schedule publishes
        nodes = ["virtual_leader"] + [f"uav_{i}" for i in range(1, n + 1)]
        assert expected_messages(DIAGNOSTICS, steps, n) == sum(
            diagnostics_step(k, steps, diagnostics_phase(node)) for node in nodes for k in range(steps + 1))
    # staggered: at most one UAV of 24 builds its diagnostics in any one step but the last
    phases = [diagnostics_phase(f"uav_{i}") for i in range(1, 25)]
    assert max(sum(diagnostics_step(k, 1250, p) for p in phases) for k in range(1250)) == 1
    with pytest.raises(ValueError):
        expected_messages(DIAGNOSTICS, 1200)
