"""uav_msgs_py.markers against rclpy: the same MarkerArray built as message objects."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from visualization_msgs.msg import Marker, MarkerArray

from uav_consensus.frames import rotation
from uav_msgs_py import markers

pytestmark = pytest.mark.ros  # rclpy's serializer is the reference

RNG = np.random.default_rng(3)
TYPES = get_typestore(Stores.ROS2_JAZZY)
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"


def zero_padding(data: bytes) -> bytes:
    """The same message with its padding bytes zeroed (rclpy leaves them as they were; rosbags
    writes zeros, as our writers do)."""
    return bytes(TYPES.serialize_cdr(TYPES.deserialize_cdr(data, MARKER_ARRAY), MARKER_ARRAY))


def reference(t_ns: int, positions, desired, pairs, xi_c, frame_id: str, axis_length: float) -> MarkerArray:
    """The view built field by field with rclpy's message objects (what the writer replaced)."""
    out = MarkerArray()

    def marker(ns: str, mid: int, kind: int, colour: tuple) -> Marker:
        m = Marker()
        m.header.frame_id = frame_id
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 10**9)
        m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x, m.scale.y, m.scale.z = markers.SCALES[ns]
        m.color.r, m.color.g, m.color.b, m.color.a = colour
        out.markers.append(m)
        return m

    def point(p) -> Point:
        return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))

    for i, (p, d) in enumerate(zip(positions, desired, strict=True)):
        marker("uavs", i, Marker.SPHERE, markers.COLOURS["uavs"]).pose.position = point(p)
        marker("desired", i, Marker.SPHERE, markers.COLOURS["desired"]).pose.position = point(d)
    links = marker("links", 0, Marker.LINE_LIST, markers.COLOURS["links"])
    links.points = [point(positions[k]) for pair in pairs for k in pair]
    rot = rotation(np.asarray(xi_c[3:], dtype=float))
    for a in range(3):
        m = marker("reference_frame", a, Marker.ARROW, markers.AXIS_COLOURS[a])
        m.points = [point(xi_c[:3]), point(xi_c[:3] + axis_length * rot[:, a])]
    return out


@pytest.mark.parametrize("n,pairs", [(6, [(0, 1), (1, 2), (2, 5), (3, 4)]), (1, []),
                                     (24, [(i, i + 1) for i in range(23)])])
def test_marker_bytes_are_the_ones_rclpy_writes(n, pairs):
    w = markers.FormationMarkersWriter(n, pairs, "world", axis_length=1.5)
    for t_ns in (0, 1_230_000_000, 12_345_678_901):  # the buffer is reused: no value may stay behind
        pos, des, xi_c = RNG.normal(size=(n, 3)), RNG.normal(size=(n, 3)), RNG.normal(size=6)
        data = w.encode(t_ns, pos, des, xi_c)
        assert data == zero_padding(serialize_message(reference(t_ns, pos, des, pairs, xi_c, "world", 1.5)))
        back = deserialize_message(data, MarkerArray)
        assert len(back.markers) == 2 * n + 4
        assert back.markers[-1].header.stamp.nanosec == t_ns % 10**9


def test_marker_bytes_decode_with_rosbags():
    pos = RNG.normal(size=(3, 3))
    data = markers.FormationMarkersWriter(3, [(0, 1), (1, 2)], "world").encode(5, pos, pos + 1, np.zeros(6))
    msg = TYPES.deserialize_cdr(data, MARKER_ARRAY)
    assert [m.ns for m in msg.markers] == ["uavs", "desired"] * 3 + ["links"] + ["reference_frame"] * 3
    assert msg.markers[2].pose.position.y == pos[1, 1]
    assert [(p.x, p.y, p.z) for p in msg.markers[6].points] == [tuple(pos[k]) for k in (0, 1, 1, 2)]


def test_making_a_writer_compiles_its_kernel_so_no_marker_pays_for_it_in_the_mission():
    import subprocess
    import sys

    code = ("from uav_consensus.frames import rotation\n"
            "assert not rotation.signatures\n"  # a fresh process: nothing compiled or loaded yet
            "from uav_msgs_py.markers import FormationMarkersWriter\n"
            "FormationMarkersWriter(3, [(0, 1)], 'world')\n"
            "print(len(rotation.signatures))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and int(out.stdout) >= 1, out.stderr
