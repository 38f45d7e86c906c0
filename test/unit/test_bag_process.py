"""The recorder's bag writer process (uav_sim.records.bag_process): what it writes, how it ends."""

from __future__ import annotations

import pytest
from rosbags.typesys import Stores, get_typestore

from uav_sim.records.bag_process import BagProcessError, PipedBagWriter
from uav_sim.records.splitbag import METADATA, Topic, recover
from uav_sim.ros.nodes.recorder import bag_qos

pytestmark = pytest.mark.ros  # the recorder module imports rclpy

STORE = get_typestore(Stores.ROS2_JAZZY)
CLOCK = "rosgraph_msgs/msg/Clock"


def clock_topic(name: str) -> Topic:
    msgdef, _ = STORE.generate_msgdef(CLOCK, ros_version=2)
    return Topic(name, CLOCK, msgdef, STORE.hash_rihs01(CLOCK), bag_qos("/clock"))


def clock_bytes(t_ns: int) -> bytes:
    Time = STORE.types["builtin_interfaces/msg/Time"]
    msg = STORE.types[CLOCK](clock=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9))
    return bytes(STORE.serialize_cdr(msg, CLOCK))


def writer(bag, split_s=1.0) -> PipedBagWriter:
    w = PipedBagWriter(bag, split_s)
    w.add_topic(clock_topic("/a"))
    w.add_topic(clock_topic("/b"))
    w.open_first()
    return w


def read_back(bag) -> dict[str, list[int]]:
    from rosbags.highlevel import AnyReader

    got: dict[str, list[int]] = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            assert msg.clock.sec * 10**9 + msg.clock.nanosec == t
            got.setdefault(conn.topic, []).append(t)
    return got


def test_a_closed_bag_holds_every_message_in_its_split_files(tmp_path):
    bag = tmp_path / "bag"
    w = writer(bag)
    times = [k * 10_000_000 for k in range(250)]  # 2.5 s of 100 Hz: three split files
    for t in times:
        w.write("/a", t, clock_bytes(t))
        w.write("/b", t, memoryview(clock_bytes(t)))  # the hand-over may pass either
    w.close()
    w.close()  # idempotent
    assert w.cpu_s is not None and w.cpu_s > 0  # what the writer process spent, for the benchmarks
    assert (bag / METADATA).is_file()
    assert sorted(p.name for p in bag.glob("*.mcap")) == ["bag_0.mcap", "bag_1.mcap", "bag_2.mcap"]
    assert read_back(bag) == {"/a": times, "/b": times}

    from mcap_ros2.reader import read_ros2_messages  # the other reader the project promises

    with open(bag / "bag_1.mcap", "rb") as f:
        stamps = [m.log_time_ns for m in read_ros2_messages(f)]
    assert sorted(stamps) == sorted(times[100:200] * 2)


def test_a_recorder_killed_mid_bag_leaves_what_a_crash_leaves_and_recover_repairs_it(tmp_path):
    bag = tmp_path / "bag"
    w = writer(bag, split_s=100.0)
    times = [k * 10_000_000 for k in range(6000)]  # several 128 KiB chunks in one file
    for t in times:
        w.write("/a", t, clock_bytes(t))
    w.flush()
    w._proc.stdin.close()  # the recorder's process is gone: the pipe ends without a close frame
    assert w._proc.wait(timeout=60) == 3
    assert not (bag / METADATA).exists()
    report = recover(bag)
    got = read_back(bag)["/a"]
    assert report.cut_files == ["bag_0.mcap"] and 0 < len(got) < len(times)
    assert got == times[:len(got)]  # every complete chunk, nothing out of order


def test_a_bag_that_exists_is_refused_with_a_one_line_reason(tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagProcessError) as err:
        writer(tmp_path / "bag")
    assert "File exists" in str(err.value) and "\n" not in str(err.value)


def test_the_offered_qos_durations_are_the_infinite_the_live_graph_offers():
    """rosbag2 records each endpoint's offered QoS as discovery reports it; a duration left at its
    default is offered as Infinite (RMW_DURATION_INFINITE), not 0/0."""
    from rclpy.duration import Infinite

    sec, nsec = divmod(Infinite.nanoseconds, 10**9)
    for topic in ("/clock", "/uav_1/state", "/leader/reference"):
        q = bag_qos(topic)[0]
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            assert q[key] == {"sec": sec, "nsec": nsec} == {"sec": 9223372036, "nsec": 854775807}, (topic, key)
