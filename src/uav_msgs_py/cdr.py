"""Serialized (CDR) form of the project's per-step messages, written and read without rclpy.

Why: a lockstep step moves about 80 messages between processes, and rclpy's conversion
between Python message objects and CDR costs 5-37 us per message (nav_msgs/Odometry
with its two 36-double covariances is the dearest); these fixed-layout messages are
encoded into a pre-allocated buffer and decoded with struct and numpy in 1-3 us. The
bytes are the ones rclpy writes (XCDR1 little endian, as Fast DDS sends them; the same
length as on the wire, padding zeroed: byte for byte what rosbags' serializer writes), so
any ROS 2 tool and the bag readers see ordinary messages.

Decoders accept both byte orders and raise CdrError on anything malformed or truncated;
the node adapters count that as a rejected message. Mapping of the values (Euler angles
in the quaternion, labels of the vectors) is the one of uav_msgs_py.units and .convert.
"""

from __future__ import annotations

import struct

import numpy as np

from uav_msgs_py.odometry_frames import ODOMETRY_VALUES, decode_values, encode_values
from uav_msgs_py.topics import WORLD_FRAME
from uav_msgs_py.units import NS

ENCAPSULATION_LE = b"\x00\x01\x00\x00"  # CDR_LE, options 0
_ORIGIN = 4  # alignment is relative to the end of the encapsulation header
_U32 = {"<": struct.Struct("<I"), ">": struct.Struct(">I")}
_STAMP = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}


class CdrError(ValueError):
    """A serialized message that is truncated, malformed or of an unknown encoding."""


def _align(offset: int, n: int) -> int:
    return offset + (-(offset - _ORIGIN) % n)


def _order(data: bytes | memoryview) -> str:
    if len(data) < 12 or data[0] != 0:
        raise CdrError("not a CDR message")
    if data[1] == 1:
        return "<"
    if data[1] == 0:
        return ">"
    raise CdrError(f"unsupported CDR encapsulation {data[1]}")


def stamp_ns(data: bytes | memoryview) -> int:
    """header.stamp (or a Clock's time) of a message that starts with one, in ns."""
    sec, nsec = _STAMP[_order(data)].unpack_from(data, _ORIGIN)
    return sec * NS + nsec


def _string_end(data: bytes | memoryview, o: int, u32: struct.Struct) -> int:
    """Offset just past the CDR string that starts (its length word, aligned) at o."""
    o = _align(o, 4)
    if o + 4 > len(data):
        raise CdrError("truncated")
    (n,) = u32.unpack_from(data, o)
    if n == 0 or o + 4 + n > len(data) or data[o + 3 + n] != 0:  # a CDR string ends in its NUL
        raise CdrError("bad string")
    return o + 4 + n


def frame_id(data: bytes | memoryview) -> bytes:
    """header.frame_id (UTF-8 bytes) of a message that starts with a std_msgs/Header."""
    end = _string_end(data, _ORIGIN + 8, _U32[_order(data)])
    return bytes(data[_ORIGIN + 12:end - 1])


def _doubles(data: bytes | memoryview, o: int, n: int, order: str) -> tuple[tuple[float, ...], int]:
    if n == 0:
        return (), o
    o = _align(o, 8)
    if n < 0 or o + 8 * n > len(data):
        raise CdrError("truncated")
    return _struct_f64(order, n).unpack_from(data, o), o + 8 * n


_F64S: dict[tuple[str, int], struct.Struct] = {}


def _struct_f64(order: str, n: int) -> struct.Struct:
    key = (order, n)
    if key not in _F64S:
        _F64S[key] = struct.Struct(f"{order}{n}d")
    return _F64S[key]


def decode_vector(data: bytes | memoryview) -> tuple[bytes, np.ndarray, np.ndarray, np.ndarray]:
    """sensor_msgs/JointState -> (frame_id, position, velocity, effort); names are skipped."""
    sender, *values = decode_vector_values(data)
    return sender, np.array(values[0]), np.array(values[1]), np.array(values[2])


def decode_vector_values(data: bytes | memoryview) -> tuple[bytes, tuple, tuple, tuple]:
    """decode_vector with plain tuples of floats (what the validation checks before arrays)."""
    sender, values, _, _ = _decode_vector_fields(data)
    return (sender, *values)


class VectorReader:
    """decode_vector_values for the messages of one topic: it learns their layout from the
    first and reads the values of the next ones at its offsets (1 us instead of 3-4). A
    message that does not fit the layout is decoded field by field, and teaches the next."""

    def __init__(self) -> None:
        self._layout: _VectorLayout | None = None

    def __call__(self, data: bytes | memoryview) -> tuple[bytes, tuple, tuple, tuple]:
        if self._layout is not None:
            values = self._layout.decode(data)
            if values is not None:
                return values
        sender, values, arrays, order = _decode_vector_fields(data)
        self._layout = _VectorLayout(bytes(data), sender, arrays, order)
        return (sender, *values)


def _decode_vector_fields(data: bytes | memoryview) -> tuple[bytes, list, list[tuple[int, int]], str]:
    """Field by field: (sender, three value tuples, (offset, count) of each array, order)."""
    order = _order(data)
    u32 = _U32[order]
    o = _string_end(data, _ORIGIN + 8, u32)
    sender = bytes(data[_ORIGIN + 12:o - 1])
    o = _align(o, 4)
    if o + 4 > len(data):
        raise CdrError("truncated")
    (n_names,) = u32.unpack_from(data, o)
    if n_names > len(data):
        raise CdrError("bad name count")
    o += 4
    for _ in range(n_names):
        o = _string_end(data, o, u32)
    out, arrays = [], []
    for _ in range(3):
        o = _align(o, 4)
        if o + 4 > len(data):
            raise CdrError("truncated")
        (n,) = u32.unpack_from(data, o)
        values, end = _doubles(data, o + 4, n, order)
        arrays.append((end - 8 * n, n))
        out.append(values)
        o = end
    return sender, out, arrays, order


class _VectorLayout:
    """Where a JointState's values sit, learnt from one message decoded field by field.

    A topic's messages all have the same frame_id, names and array lengths: they differ
    only in the stamp and the doubles. A message of the same length whose other bytes
    (encapsulation, frame_id, names, counts, padding) equal the learnt ones parses the same
    way field by field, so its values are at the learnt offsets."""

    __slots__ = ("head", "fixed", "arrays", "sender")

    def __init__(self, data: bytes, sender: bytes, arrays: list[tuple[int, int]], order: str):
        self.head = data[:_ORIGIN]
        self.fixed = []  # (start, end, bytes): everything after the stamp but the doubles
        o = _ORIGIN + 8
        for offset, n in arrays:
            self.fixed.append((o, offset, data[o:offset]))
            o = offset + 8 * n
        self.fixed.append((o, len(data), data[o:]))
        self.arrays = [(offset, _struct_f64(order, n)) for offset, n in arrays]
        self.sender = sender

    def decode(self, data: bytes | memoryview) -> tuple[bytes, tuple, tuple, tuple] | None:
        """The values, or None if the bytes differ from the layout's (then decode field by field)."""
        if len(data) != self.fixed[-1][1] or data[:_ORIGIN] != self.head:
            return None
        for start, end, want in self.fixed:
            if data[start:end] != want:
                return None
        (o1, s1), (o2, s2), (o3, s3) = self.arrays
        return self.sender, s1.unpack_from(data, o1), s2.unpack_from(data, o2), s3.unpack_from(data, o3)


def decode_odometry(data: bytes | memoryview) -> tuple[bytes, bytes, np.ndarray]:
    """nav_msgs/Odometry -> (frame_id, child_frame_id, 12-state [p, v, (phi, theta, psi), Euler
    rates]), the twist read in the body frame (uav_msgs_py.odometry_frames)."""
    order = _order(data)
    frame, child, o = _frame_ids(data, _U32[order])
    pose, o = _doubles(data, o, 7, order)
    twist, o = _doubles(data, o + 8 * 36, 6, order)  # past the pose covariance
    if o + 8 * 36 > len(data):
        raise CdrError("truncated")
    state = np.empty(12)
    decode_values(np.array(pose), np.array(twist), state)
    return frame, child, state


def _frame_ids(data: bytes | memoryview, u32: struct.Struct) -> tuple[bytes, bytes, int]:
    """An Odometry's (header.frame_id, child_frame_id, the offset past them)."""
    o = _string_end(data, _ORIGIN + 8, u32)
    child_at = _align(o, 4) + 4
    end = _string_end(data, o, u32)
    return bytes(data[_ORIGIN + 12:o - 1]), bytes(data[child_at:end - 1]), end


def odometry_pose(data: bytes | memoryview) -> tuple[float, ...]:
    """nav_msgs/Odometry -> pose.pose as it is sent: (x, y, z, qx, qy, qz, qw)."""
    order = _order(data)
    return _doubles(data, _frame_ids(data, _U32[order])[2], 7, order)[0]


def decode_point(data: bytes | memoryview) -> tuple[bytes, np.ndarray]:
    """geometry_msgs/PointStamped -> (frame_id, [x, y, z])."""
    order = _order(data)
    o = _string_end(data, _ORIGIN + 8, _U32[order])
    values, _ = _doubles(data, o, 3, order)
    return bytes(data[_ORIGIN + 12:o - 1]), np.array(values)


ODOMETRY = "nav_msgs/msg/Odometry"
_WORLD = WORLD_FRAME.encode()
DECODERS = {"sensor_msgs/msg/JointState": decode_vector, ODOMETRY: decode_odometry,
            "geometry_msgs/msg/PointStamped": decode_point}


def sender_of(data: bytes | memoryview, type_name: str) -> bytes:
    """The sender of a message that decodes whole as `type_name` (CdrError if it does not):
    header.frame_id, or an Odometry's child_frame_id (b"" when its frame_id is not "world")."""
    if type_name == ODOMETRY:
        decode_odometry(data)  # whole, or CdrError
        return sender(data, odometry=True)
    decode = DECODERS.get(type_name)
    return decode(data)[0] if decode else frame_id(data)


def sender(data: bytes | memoryview, odometry: bool) -> bytes:
    """The sender named in a message, without decoding its values: header.frame_id, or for an
    Odometry its child_frame_id, b"" when the pose is not in "world" (no UAV sends that)."""
    if not odometry:
        return frame_id(data)
    frame, child, _ = _frame_ids(data, _U32[_order(data)])
    return child if frame == _WORLD else b""


# --- writers: a buffer laid out once, then only the stamp and the values change -----------

class Layout:
    """Builds a message's bytes field by field, recording where the doubles go."""

    def __init__(self):
        self.buf = bytearray(ENCAPSULATION_LE)

    def pad(self, n: int) -> None:
        self.buf += bytes(_align(len(self.buf), n) - len(self.buf))

    def u32(self, v: int) -> None:
        self.pad(4)
        self.buf += struct.pack("<I", v)

    def string(self, s: str) -> None:
        raw = s.encode() + b"\0"
        self.u32(len(raw))
        self.buf += raw

    def doubles(self, n: int) -> int:
        """Room for n doubles (aligned when n > 0, as Fast CDR does): their offset."""
        if n:
            self.pad(8)
        at = len(self.buf)
        self.buf += bytes(8 * n)
        return at


class _Writer:
    """One pre-laid-out message: set the stamp and the values, take bytes()."""

    def __init__(self, buf: bytearray, fields: list[tuple[int, int]]):
        self.buf = buf
        self.view = np.frombuffer(buf, np.uint8)
        self.fields = [self.view[at:at + 8 * n].view("<f8") for at, n in fields]

    def _stamp(self, t_ns: int) -> None:
        pack_stamp(self.buf, _ORIGIN, t_ns)


def _header(lay: Layout, sender: str) -> None:
    lay.buf += bytes(8)  # stamp
    lay.string(sender)


class VectorWriter(_Writer):
    """sensor_msgs/JointState of fixed labels; position/velocity/effort of fixed lengths."""

    def __init__(self, sender: str, names: tuple[str, ...], sizes: tuple[int, int, int]):
        lay = Layout()
        _header(lay, sender)
        lay.u32(len(names))
        for name in names:
            lay.string(name)
        fields = []
        for n in sizes:
            lay.u32(n)
            fields.append((lay.doubles(n), n))
        super().__init__(lay.buf, fields)

    def encode(self, t_ns: int, *values: np.ndarray | None) -> bytes:
        """Stamp and values (position, velocity, effort; None leaves a field as it is)."""
        self._stamp(t_ns)
        for field, v in zip(self.fields, values, strict=False):
            if v is not None and field.size:
                field[:] = v
        return bytes(self.buf)


class OdometryWriter(_Writer):
    """nav_msgs/Odometry of one UAV: the pose in "world", the twist in its body frame
    (child_frame_id = sender; uav_msgs_py.odometry_frames), covariances zero."""

    def __init__(self, sender: str):
        lay = Layout()
        _header(lay, WORLD_FRAME)
        lay.string(sender)
        pose = lay.doubles(7 + 36)
        twist = lay.doubles(6 + 36)
        super().__init__(lay.buf, [(pose, 7), (twist, 6)])
        self._values = np.empty(ODOMETRY_VALUES)

    def encode(self, t_ns: int, state: np.ndarray) -> bytes:
        self._stamp(t_ns)
        pose, twist = self.fields
        v = self._values
        encode_values(np.asarray(state, dtype=np.float64), v)
        pose[:3] = state[0:3]
        pose[3:7] = v[0:4]
        twist[:] = v[4:10]
        return bytes(self.buf)


class PointWriter(_Writer):
    """geometry_msgs/PointStamped."""

    def __init__(self, sender: str):
        lay = Layout()
        _header(lay, sender)
        super().__init__(lay.buf, [(lay.doubles(3), 3)])

    def encode(self, t_ns: int, p: np.ndarray) -> bytes:
        self._stamp(t_ns)
        self.fields[0][:] = p[:3]
        return bytes(self.buf)


def pack_stamp(buf: bytearray, offset: int, t_ns: int) -> None:
    """Write a builtin_interfaces/Time of t_ns at `offset` of a little-endian message."""
    _STAMP["<"].pack_into(buf, offset, *divmod(int(t_ns), NS))


def encode_diagnostics(t_ns: int, node: str, level: int, message: str, values: list[tuple[str, str]]) -> bytes:
    """diagnostic_msgs/DiagnosticArray of one node's one DiagnosticStatus (name = hardware_id
    = frame_id = node), without building rclpy's message objects (26 us against 42 us with
    24 key-values in benchmarks/results/message_codec.md)."""
    lay = Layout()
    _header(lay, node)
    pack_stamp(lay.buf, _ORIGIN, t_ns)
    lay.u32(1)  # one status
    lay.buf.append(level)  # byte, no alignment
    for text in (node, message, node):  # name, message, hardware_id
        lay.string(text)
    lay.u32(len(values))
    for key, value in values:
        lay.string(key)
        lay.string(value)
    return bytes(lay.buf)


def encode_clock(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return ENCAPSULATION_LE + _STAMP["<"].pack(*divmod(int(t_ns), NS))

