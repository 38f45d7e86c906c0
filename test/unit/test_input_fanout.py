"""The input fan-out of a process's mission nodes (mission_node.InputFanout, decode_input):
one decode a message for every node that parses its topic alike, the same verdict to each."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS 2 Python client (ros-jazzy-rclpy wheels) is not installed")

from uav_msgs_py import cdr  # noqa: E402
from uav_msgs_py.topics import XI_NAMES  # noqa: E402
from uav_sim.ros.nodes.mission_node import InputFanout, decode_input  # noqa: E402
from uav_sim.ros.nodes.uav_node import consensus_parser  # noqa: E402

pytestmark = pytest.mark.ros  # the nodes' input path imports rclpy

DT_NS = 10_000_000
TOPIC = "/uav_2/consensus"


class Heard:
    """A stand-in node: what MissionNode._accept was given."""

    def __init__(self):
        self.calls = []

    def _accept(self, topic, verdict, now_ns):
        self.calls.append((topic, verdict, now_ns))


def message(step: int, sender: str = "uav_2", xi=None) -> bytes:
    xi = np.arange(6.0) if xi is None else xi
    return cdr.VectorWriter(sender, XI_NAMES, (6, 6, 6)).encode(step * DT_NS, xi, np.zeros(6), np.zeros(6))


def test_every_node_gets_one_decode_of_each_message():
    parsed = []
    parse = consensus_parser()

    def counting_parse(data):
        parsed.append(data)
        return parse(data)
    fan = InputFanout(TOPIC, counting_parse, b"uav_2", DT_NS)
    nodes = [Heard() for _ in range(3)]
    fan.nodes.extend(nodes)
    fan(message(7))
    assert len(parsed) == 1
    verdicts = [n.calls for n in nodes]
    assert all(len(c) == 1 for c in verdicts)
    (topic, (step, payload, reason), now_ns), = verdicts[0]
    assert (topic, step, reason) == (TOPIC, 7, None)
    assert np.array_equal(payload[0], np.arange(6.0))
    assert all(c[0][1] is verdicts[0][0][1] and c[0][2] == now_ns for c in verdicts)  # one verdict, one arrival time


def test_what_does_not_depend_on_the_reader_is_rejected_for_every_node():
    fan = InputFanout(TOPIC, consensus_parser(), b"uav_2", DT_NS)
    nodes = [Heard(), Heard()]
    fan.nodes.extend(nodes)
    fan(message(3, sender="uav_9"))  # an impostor's frame_id
    fan(message(4, xi=np.array([0.0, np.nan, 0, 0, 0, 0])))  # a non-finite value
    fan(message(5)[:40])  # truncated
    for n in nodes:
        assert [c[1][2] for c in n.calls] == ["unexpected_sender", "non_finite", "wrong_size"]


def test_decode_input_leaves_the_step_check_to_the_reader():
    step, _, reason = decode_input(message(10 ** 6), consensus_parser(), b"uav_2", DT_NS)
    assert (step, reason) == (10 ** 6, None)  # far in the future: only the reader knows its clock



def test_a_state_names_its_sender_in_child_frame_id_with_its_pose_in_world():
    """nav_msgs/Odometry by its definition: a node takes uav_2's state only with header.frame_id
    "world" and child_frame_id exactly uav_2 (the bag readers check the same, bag_checks)."""
    from rclpy.serialization import serialize_message

    from uav_msgs_py import convert
    from uav_sim.ros.nodes.uav_node import _parse_state

    state = np.zeros(12)
    good = cdr.OdometryWriter("uav_2").encode(3 * DT_NS, state)
    assert decode_input(good, _parse_state, b"uav_2", DT_NS)[2] is None
    forged = cdr.OdometryWriter("uav_2\0x").encode(3 * DT_NS, state)  # rclpy would cut the string at the NUL
    assert decode_input(forged, _parse_state, b"uav_2", DT_NS)[2] == "unexpected_sender"
    for frame, child, reason in (("uav_2", "uav_2", "wrong_frame"), ("world", "uav_3", "unexpected_sender"),
                                 ("world ", "uav_2", "wrong_frame"), ("World", "uav_2", "wrong_frame")):
        msg = convert.fill_odometry(convert.new_odometry(child), 3 * DT_NS, state)
        msg.header.frame_id = frame
        assert decode_input(serialize_message(msg), _parse_state, b"uav_2", DT_NS)[2] == reason, (frame, child)
