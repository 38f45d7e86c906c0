"""tf2_msgs/TFMessage as CDR bytes: the world -> uav_i and world -> reference transforms.

Why bytes: PyPI has no ros-jazzy-tf2-msgs wheel, so the graph cannot publish /tf live; the
recorder writes it into the bag instead, from the states and references it records, where
rosbags, Foxglove, `ros2 bag play` and tf2 know the type. Each message holds one
TransformStamped, laid out once per child frame (the layout is fixed by the two frame
names), so a message only writes its stamp, translation and rotation.
"""

from __future__ import annotations

import struct

import numpy as np

from uav_msgs_py.cdr import _ORIGIN, Layout, pack_stamp
from uav_msgs_py.topics import TF as TF_TOPIC
from uav_msgs_py.topics import TF_TYPE
from uav_msgs_py.units import euler_to_quaternion

__all__ = ["REFERENCE_FRAME", "STAMP_OFFSET", "TF_TOPIC", "TF_TYPE", "TransformWriter"]
REFERENCE_FRAME = "reference"  # child frame of the controlled reference xi_c
STAMP_OFFSET = _ORIGIN + 4  # after the sequence length: where header_stamp_ns finds the stamp
_DOUBLES = struct.Struct("<7d")


class TransformWriter:
    """TFMessage bytes of one transform parent -> child."""

    def __init__(self, parent: str, child: str):
        lay = Layout()
        lay.u32(1)  # one TransformStamped
        lay.pad(4)
        assert len(lay.buf) == STAMP_OFFSET
        lay.buf += bytes(8)  # header.stamp
        lay.string(parent)
        lay.string(child)
        self._values = lay.doubles(7)  # translation x y z, rotation x y z w
        self._buf = lay.buf

    def encode(self, t_ns: int, translation: tuple | np.ndarray, quaternion: tuple | np.ndarray) -> bytes:
        """The message at t_ns: translation (3,), rotation as the quaternion (x, y, z, w)."""
        pack_stamp(self._buf, STAMP_OFFSET, t_ns)
        _DOUBLES.pack_into(self._buf, self._values, *translation[:3], *quaternion[:4])
        return bytes(self._buf)

    def encode_euler(self, t_ns: int, xi: np.ndarray) -> bytes:
        """The message of a frame xi = [x, y, z, alpha, beta, gamma] (R = Rz(gamma) Ry(beta) Rx(alpha))."""
        return self.encode(t_ns, xi[:3], euler_to_quaternion(float(xi[3]), float(xi[4]), float(xi[5])))
