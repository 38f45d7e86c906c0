"""uav_msgs_py: numpy -> message -> bytes -> message -> numpy round trips, names, QoS."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from uav_msgs_py import convert
from uav_msgs_py.qos import DATA_QOS, qos_for
from uav_msgs_py.topics import CLOCK, LEADER_REFERENCE, MARKERS, UAV_KINDS, all_topics, uav_name, uav_topic
from uav_sim.ros.transport.qos_profiles import profile_for

pytestmark = pytest.mark.ros  # rclpy messages and QoS profiles

rng = np.random.default_rng(7)


def wire(msg, cls):
    return deserialize_message(serialize_message(msg), cls)


def test_joint_state_vectors_are_exact():
    xi, dxi, ddxi = rng.normal(size=6) * 1e3, rng.normal(size=6) * 1e-7, rng.normal(size=6)
    msg = convert.fill_vector(convert.new_consensus("uav_2"), 123_450_000_000, xi, dxi, ddxi)
    back = wire(msg, JointState)
    out = convert.vector_arrays(back)
    for a, b in zip(out, (xi, dxi, ddxi), strict=True):
        assert np.array_equal(a, b)
    assert back.header.frame_id == "uav_2" and list(back.name) == ["x", "y", "z", "alpha", "beta", "gamma"]
    assert convert.stamp_ns(back.header.stamp) == 123_450_000_000


def test_correction_carries_status():
    c_a, u_r = rng.normal(size=6), rng.normal(size=6)
    back = wire(convert.fill_correction(convert.new_correction("virtual_leader"), 10_000_000, c_a, u_r, 2), JointState)
    c2, u2, status = convert.correction_arrays(back)
    assert np.array_equal(c2, c_a) and np.array_equal(u2, u_r) and status == 2


def test_odometry_state_round_trip():
    state = rng.normal(size=12)
    state[6:9] = [0.3, -0.2, 1.1]
    back = convert.odometry_to_state(wire(convert.fill_odometry(convert.new_odometry("uav_1"), 0, state), Odometry))
    assert np.array_equal(back[:3], state[:3])  # the position travels as it is
    # the velocity and the rates via the body frame, the attitude via the quaternion
    np.testing.assert_allclose(back[3:], state[3:], rtol=0, atol=1e-14)


def test_point_round_trip():
    p = rng.normal(size=3)
    back = wire(convert.fill_point(convert.new_point("uav_3"), 5, p), PointStamped)
    assert np.array_equal(convert.point_array(back), p)


@pytest.mark.parametrize("angles", [(0.1, 0.2, 0.3), (-1.2, 0.7, -2.9), (0.0, 0.0, 0.0)])
def test_quaternion_is_the_zyx_rotation(angles):
    from uav_consensus.frames import rotation

    x, y, z, w = convert.euler_to_quaternion(*angles)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(r, rotation(np.array(angles)), atol=1e-12)


def test_non_finite_values_are_detected():
    assert convert.all_finite(np.ones(3), np.zeros(2))
    assert not convert.all_finite(np.ones(3), np.array([0.0, np.nan]))
    assert not convert.all_finite(np.array([np.inf]))


def test_topic_names_and_qos():
    assert uav_name(0) == "uav_1" and uav_topic(2, "state") == "/uav_3/state"
    topics = all_topics(6, lockstep=True)
    assert len(topics) == 6 * len(UAV_KINDS) + 3 + 1 + 1 + 1 and topics[CLOCK] == "rosgraph_msgs/msg/Clock"
    assert topics["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
    assert topics[MARKERS] == "visualization_msgs/msg/MarkerArray"
    assert CLOCK not in all_topics(6, lockstep=False)
    assert topics[LEADER_REFERENCE] == "sensor_msgs/msg/JointState"
    assert qos_for("/uav_1/state") == DATA_QOS
    assert DATA_QOS.as_dict() == {"history": "keep_last", "depth": 1000, "reliability": "reliable",
                                  "durability": "volatile"}
    p = profile_for("/uav_1/state")
    assert (p.depth, p.reliability.name, p.durability.name, p.history.name) == (
        1000, "RELIABLE", "VOLATILE", "KEEP_LAST")
    # a mission keeps all its steps for repair, within 1000..10000
    assert [qos_for("/uav_1/state", steps).depth for steps in (50, 1200, 10**6)] == [1000, 1201, 10_000]
    assert profile_for(CLOCK, 1200).depth == 1201 and qos_for(CLOCK, 1200).reliability == "reliable"
    with pytest.raises(KeyError):
        uav_topic(0, "battery")


def test_control_topics_are_transient_local_whatever_the_mission_length():
    """The clock's drops and a partial run's announcements reach nodes that join late."""
    from uav_msgs_py.topics import DROPPED, PARTS

    for topic in (DROPPED, PARTS):
        for steps in (None, 50, 10**6):
            spec = qos_for(topic, steps)
            assert (spec.reliability, spec.durability) == ("reliable", "transient_local"), (topic, steps)
        p = profile_for(topic)
        assert (p.reliability.name, p.durability.name) == ("RELIABLE", "TRANSIENT_LOCAL")
    assert qos_for(DROPPED).depth == 10 and qos_for(PARTS).depth == 100
