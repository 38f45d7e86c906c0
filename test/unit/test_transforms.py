"""/tf in the bag: TFMessage bytes as rosbags writes them, and the transforms of recorded messages."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from uav_consensus.frames import rotation
from uav_msgs_py import cdr
from uav_msgs_py.topics import LEADER_REFERENCE, TF, XI_NAMES, bag_topics, expected_messages, uav_topic
from uav_msgs_py.transforms import TF_TYPE, TransformWriter
from uav_sim.records.transforms_bag import TransformsOfMessages

TYPES = get_typestore(Stores.ROS2_JAZZY)


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("child", ["uav_1", "uav_12", "reference", "a_frame_name_of_odd_length"])
def test_a_transform_is_byte_for_byte_the_message_rosbags_serializes(child):
    rng = np.random.default_rng(len(child))
    t_ns = 1_234_567_891_011
    translation, q = rng.normal(0, 3, 3), rng.normal(0, 1, 4)
    q /= np.linalg.norm(q)
    data = TransformWriter("world", child).encode(t_ns, translation, q)
    T = TYPES.types
    sec, nsec = divmod(t_ns, 1_000_000_000)
    msg = T[TF_TYPE](transforms=[T["geometry_msgs/msg/TransformStamped"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                         frame_id="world"),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=translation[0], y=translation[1], z=translation[2]),
            rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])))])
    assert data == bytes(TYPES.serialize_cdr(msg, TF_TYPE))
    from uav_sim.ros.nodes.recorder import header_stamp_ns

    assert header_stamp_ns(data, TF) == t_ns  # where the bag writer takes the log time from


def test_a_state_and_a_reference_give_the_frames_they_describe():
    n = 3
    tf = TransformsOfMessages(n)
    state = np.array([1.0, -2.0, 3.0, 0.1, 0.2, 0.3, 0.05, -0.04, 0.7, 0.0, 0.0, 0.0])
    odom = cdr.OdometryWriter("uav_2").encode(5_000_000, state)
    msg = TYPES.deserialize_cdr(tf.of(uav_topic(1, "state"), odom), TF_TYPE)
    (t,) = msg.transforms
    assert (t.header.frame_id, t.child_frame_id) == ("world", "uav_2")
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (0, 5_000_000)
    assert [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z] == list(state[:3])
    xi = np.array([4.0, 5.0, 6.0, 0.1, -0.2, 0.9])
    ref = cdr.VectorWriter("virtual_leader", XI_NAMES, (6, 6, 6)).encode(7_000_000, xi, xi * 0, xi * 0)
    (r,) = TYPES.deserialize_cdr(tf.of(LEADER_REFERENCE, ref), TF_TYPE).transforms
    assert r.child_frame_id == "reference"
    q = r.transform.rotation
    np.testing.assert_allclose(_quat_matrix((q.x, q.y, q.z, q.w)), rotation(xi[3:6]), atol=1e-12)
    assert tf.of(uav_topic(0, "consensus"), ref) is None  # no frame
    assert tf.of(uav_topic(0, "state"), b"\x00\x01\x00\x00garbage") is None  # undecodable: no one's transform
    assert len(tf.of_batch(uav_topic(2, "state"), [odom, odom])) == 2


def test_the_bag_lists_tf_with_one_transform_a_state_and_a_reference():
    topics = bag_topics(4, lockstep=False)
    assert topics[TF] == TF_TYPE
    assert expected_messages(TF, 100, 4) == 5 * 101
