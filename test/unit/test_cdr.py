"""uav_msgs_py.cdr against two independent CDR implementations: rclpy's and rosbags'."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from uav_msgs_py import cdr, convert
from uav_msgs_py.topics import CORRECTION_NAMES, XI_NAMES, ZETA_NAMES

pytestmark = pytest.mark.ros  # rclpy's serializer is the reference

TYPES = get_typestore(Stores.ROS2_JAZZY)
RNG = np.random.default_rng(7)


def _state() -> np.ndarray:
    s = RNG.normal(size=12)
    s[6:9] = RNG.uniform(-1.2, 1.2, 3)  # inside the range quaternion <-> Euler inverts
    return s


@pytest.mark.parametrize("names,sizes", [(XI_NAMES, (6, 6, 6)), (ZETA_NAMES, (6, 0, 0)),
                                         (CORRECTION_NAMES, (7, 7, 0))])
def test_vector_bytes_are_the_ones_rosbags_writes_and_rclpy_reads(names, sizes):
    w = cdr.VectorWriter("virtual_leader", names, sizes)
    for _ in range(3):  # the buffer is reused: later values must not keep earlier ones
        t = int(RNG.integers(0, 10**11))
        values = [RNG.normal(size=n) for n in sizes]
        data = w.encode(t, *values)
        msg = TYPES.deserialize_cdr(data, "sensor_msgs/msg/JointState")  # checks the exact length
        assert TYPES.serialize_cdr(msg, "sensor_msgs/msg/JointState") == data
        ros = deserialize_message(data, JointState)
        assert ros.header.frame_id == "virtual_leader" and list(ros.name) == list(names)
        assert convert.stamp_ns(ros.header.stamp) == t
        for got, want in zip((ros.position, ros.velocity, ros.effort), values, strict=True):
            np.testing.assert_array_equal(np.asarray(got), want)


def test_vector_decoding_of_rclpy_bytes():
    values = [RNG.normal(size=6) for _ in range(3)]
    msg = convert.fill_vector(convert.new_consensus("uav_3"), 123_450_000_000, *values)
    sender, *arrays = cdr.decode_vector(serialize_message(msg))
    assert sender == b"uav_3"
    for got, want in zip(arrays, values, strict=True):
        np.testing.assert_array_equal(got, want)
    assert cdr.stamp_ns(serialize_message(msg)) == 123_450_000_000
    empty = convert.fill_vector(convert.new_maxdist("uav_3"), 5, values[0])
    _, zeta, rate, acc = cdr.decode_vector(serialize_message(empty))
    np.testing.assert_array_equal(zeta, values[0])
    assert rate.size == 0 and acc.size == 0


def test_odometry_both_ways():
    """The pose in "world", the sender in child_frame_id; the bytes are rosbags' and rclpy's."""
    w = cdr.OdometryWriter("uav_12")
    for _ in range(3):
        s, t = _state(), int(RNG.integers(0, 10**11))
        data = w.encode(t, s)
        msg = TYPES.deserialize_cdr(data, "nav_msgs/msg/Odometry")
        assert TYPES.serialize_cdr(msg, "nav_msgs/msg/Odometry") == data
        ros = deserialize_message(data, Odometry)
        assert (ros.header.frame_id, ros.child_frame_id) == ("world", "uav_12")
        np.testing.assert_allclose(convert.odometry_to_state(ros), s, atol=1e-12)
        rclpy_bytes = serialize_message(convert.fill_odometry(convert.new_odometry("uav_12"), t, s))
        assert rclpy_bytes == data  # rclpy's message filled by convert: the same bytes
        frame, sender, state = cdr.decode_odometry(rclpy_bytes)
        assert (frame, sender) == (b"world", b"uav_12") and cdr.stamp_ns(rclpy_bytes) == t
        assert cdr.sender(data, odometry=True) == b"uav_12" == cdr.sender_of(data, "nav_msgs/msg/Odometry")
        np.testing.assert_allclose(state, s, atol=1e-12)
        np.testing.assert_array_equal(state, convert.odometry_to_state(ros))  # every decoder: the same bits


def test_an_odometry_not_in_world_names_no_sender():
    ros = convert.fill_odometry(convert.new_odometry("uav_2"), 5, _state())
    ros.header.frame_id = "uav_2"  # the convention before the body twist: the sender in both ids
    data = serialize_message(ros)
    assert cdr.sender(data, odometry=True) == b"" == cdr.sender_of(data, "nav_msgs/msg/Odometry")
    assert cdr.frame_id(data) == b"uav_2"


def test_point_and_clock():
    p = RNG.normal(size=3)
    data = cdr.PointWriter("uav_2").encode(77, p)
    assert TYPES.serialize_cdr(TYPES.deserialize_cdr(data, "geometry_msgs/msg/PointStamped"),
                               "geometry_msgs/msg/PointStamped") == data
    ros = deserialize_message(data, PointStamped)
    np.testing.assert_array_equal(convert.point_array(ros), p)
    assert cdr.decode_point(serialize_message(ros))[0] == b"uav_2"
    clock = cdr.encode_clock(12 * 10**9 + 5)
    assert clock == serialize_message(convert.clock_msg(12 * 10**9 + 5))
    assert cdr.stamp_ns(clock) == 12 * 10**9 + 5


def test_big_endian_is_read():
    msg = TYPES.deserialize_cdr(cdr.VectorWriter("uav_1", ZETA_NAMES, (6, 0, 0)).encode(9, np.arange(6.0)),
                                "sensor_msgs/msg/JointState")
    big = TYPES.serialize_cdr(msg, "sensor_msgs/msg/JointState", little_endian=False)
    sender, zeta, _, _ = cdr.decode_vector(big)
    assert sender == b"uav_1" and cdr.stamp_ns(big) == 9
    np.testing.assert_array_equal(zeta, np.arange(6.0))


@pytest.mark.parametrize("decode", [cdr.decode_vector, cdr.decode_odometry, cdr.decode_point, cdr.frame_id])
def test_truncated_or_garbage_bytes_raise_cdr_error(decode):
    good = {cdr.decode_vector: cdr.VectorWriter("uav_1", XI_NAMES, (6, 6, 6)).encode(1, *[np.ones(6)] * 3),
            cdr.decode_odometry: cdr.OdometryWriter("uav_1").encode(1, _state()),
            cdr.decode_point: cdr.PointWriter("uav_1").encode(1, np.ones(3)),
            cdr.frame_id: cdr.PointWriter("uav_1").encode(1, np.ones(3))}[decode]
    decode(good)
    cuts = [good[:n] for n in (0, 3, 11, 15, 17, len(good) // 2, len(good) - 1)]
    if decode is cdr.frame_id:
        cuts = cuts[:5]  # the frame id ends early in the message
    for bad in cuts:
        with pytest.raises(cdr.CdrError):
            decode(bad)
    huge_count = bytearray(good)
    huge_count[12:16] = (2**31).to_bytes(4, "little")  # frame_id length beyond the message
    with pytest.raises(cdr.CdrError):
        decode(bytes(huge_count))
    with pytest.raises(cdr.CdrError):
        decode(b"\x00\x07\x00\x00" + good[4:])  # an encapsulation it does not read


def test_a_vector_reader_decodes_as_field_by_field_whatever_the_bytes_change():
    """A reader takes the learnt offsets for a message that fits its layout; anything that
    changes the structure bytes (sender, counts, byte order) is decoded field by field."""
    for sender in ("uav_1", "uav_12", "virtual_leader"):
        for names, sizes in [(XI_NAMES, (6, 6, 6)), (ZETA_NAMES, (6, 0, 0)), (CORRECTION_NAMES, (7, 7, 0))]:
            w, read = cdr.VectorWriter(sender, names, sizes), cdr.VectorReader()
            for k in range(3):
                values = [RNG.normal(size=n) for n in sizes]
                data = bytes(w.encode(k, *values))
                assert read(data) == cdr.decode_vector_values(data)
                assert read(data)[0] == sender.encode()
                assert [list(v) for v in read(data)[1:]] == [v.tolist() for v in values]
    read = cdr.VectorReader()
    a = bytes(cdr.VectorWriter("uav_1", XI_NAMES, (6, 6, 6)).encode(5, *[np.ones(6)] * 3))
    b = bytes(cdr.VectorWriter("uav_2", XI_NAMES, (6, 6, 6)).encode(5, *[np.ones(6)] * 3))
    assert len(a) == len(b) and read(a)[0] == b"uav_1"
    assert read(b)[0] == b"uav_2" and read(a)[0] == b"uav_1"  # same length, another sender
    msg = TYPES.deserialize_cdr(a, "sensor_msgs/msg/JointState")
    big = TYPES.serialize_cdr(msg, "sensor_msgs/msg/JointState", little_endian=False)
    assert len(big) == len(a) and read(a) == read(big) == read(a)
    shorter = bytearray(a)  # ... count (4 bytes), padding (4), six doubles: the effort
    shorter[-56:-52] = (5).to_bytes(4, "little")  # effort count 6 -> 5, same length
    assert read(a)[3] == (1.0,) * 6 and read(bytes(shorter))[3] == (1.0,) * 5
    padded = bytearray(a)
    padded[-52:-48] = b"\xff" * 4  # garbage in the padding: nothing to read there
    assert read(a) == read(bytes(padded)) == cdr.decode_vector_values(bytes(padded))
    for bad, why in ((a[:-1], "truncated"), (b"\x00\x07" + a[2:], "encapsulation 7")):  # cut; unknown encoding
        read(a)
        with pytest.raises(cdr.CdrError, match=why):
            cdr.decode_vector_values(bad)
        with pytest.raises(cdr.CdrError, match=why):
            read(bad)
    longer = a + b"\x00" * 8  # trailing bytes after the last field: CDR readers ignore them
    read(a)
    assert read(longer) == cdr.decode_vector_values(longer) == read(a)


def test_diagnostics_bytes_are_rclpys_with_the_padding_zeroed():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    diag = "diagnostic_msgs/msg/DiagnosticArray"
    for level, message, values in [(0, "ok", []), (1, "2 rejected, 1 topics with extra publishers",
                                                    [("received /uav_2/consensus", "1201"),
                                                     ("rejected /uav_2/consensus non_finite", "2"), ("é", "")])]:
        status = DiagnosticStatus(name="uav_12", hardware_id="uav_12", level=bytes([level]), message=message,
                                  values=[KeyValue(key=k, value=v) for k, v in values])
        msg = DiagnosticArray(status=[status])
        convert.set_stamp(msg.header.stamp, 98_760_000_000)
        msg.header.frame_id = "uav_12"
        ours = cdr.encode_diagnostics(98_760_000_000, "uav_12", level, message, values)
        ros = serialize_message(msg)
        assert len(ours) == len(ros)
        assert ours == bytes(TYPES.serialize_cdr(TYPES.deserialize_cdr(ros, diag), diag))  # rclpy's padding is garbage
        back = deserialize_message(ours, DiagnosticArray)
        assert back.status[0].level == bytes([level]) and back.status[0].message == message
        assert [(kv.key, kv.value) for kv in back.status[0].values] == values
