"""Split files that never overlap: whatever order messages arrive in, each file of a bag holds one
contiguous range of log time, log times never go back, and the stamps stay in the messages.

Messages stamped every 10 ms arrive late by up to 300 ms (a busy realtime recorder), across
1 s splits: as written before, a late message landed in the next file and `ros2 bag play`
or rosbags' Reader, reading in file order, saw time jump back.
"""

from __future__ import annotations

import random

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from uav_sim.records.splitbag import SplitBagWriter, Topic, recover

STORE = get_typestore(Stores.ROS2_JAZZY)
CLOCK = "rosgraph_msgs/msg/Clock"
MS = 10_000_000


def clock(t_ns: int) -> bytes:
    Time = STORE.types["builtin_interfaces/msg/Time"]
    return bytes(STORE.serialize_cdr(STORE.types[CLOCK](clock=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)), CLOCK))


def late_arrivals(seed: int, n: int = 600, late_ms: int = 300) -> list[int]:
    """Stamps k * 10 ms in the order they arrive when each is up to late_ms late."""
    rng = random.Random(seed)
    arrival = [(k * 10 + rng.uniform(0, late_ms) * (rng.random() < 0.2), k * MS) for k in range(n)]
    return [t for _, t in sorted(arrival)]


def write(bag, stamps: list[int], split_s: float = 1.0, close: bool = True):
    msgdef, _ = STORE.generate_msgdef(CLOCK, ros_version=2)
    w = SplitBagWriter(bag, split_s=split_s)
    w.add_topic(Topic("/clock", CLOCK, msgdef, STORE.hash_rihs01(CLOCK), []))
    for t in stamps:
        w.write("/clock", t, clock(t))
    if close:
        w.close()
    return w


def per_file(bag) -> list[list[tuple[int, int]]]:
    """(log time, publish time) of each message, file by file in file order."""
    out = []
    for path in sorted(bag.glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1])):
        with open(path, "rb") as f:
            out.append([(m.log_time, m.publish_time) for _, _, m in make_reader(f).iter_messages(log_time_order=False)])
    return out


@pytest.mark.parametrize("seed", range(8))
def test_late_messages_never_make_files_overlap_or_time_go_back(tmp_path, seed):
    stamps = late_arrivals(seed)
    assert stamps != sorted(stamps)  # some do arrive late
    write(tmp_path / "b", stamps)
    files = per_file(tmp_path / "b")
    assert len(files) >= 5
    logs = [t for f in files for t, _ in f]
    assert logs == sorted(logs)  # in file order, then in each file's order: never back
    for a, b in zip(files, files[1:], strict=False):
        assert a[-1][0] <= b[0][0]  # one contiguous range a file
    assert sorted(p for f in files for _, p in f) == sorted(stamps)  # every stamp kept as the publish time
    # a late message is logged at the newest log time written, never before its own stamp
    assert all(t >= p for f in files for t, p in f)
    meta = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for f, entry in zip(files, meta["files"], strict=True):
        assert entry["starting_time"]["nanoseconds_since_epoch"] == f[0][0]
        assert entry["duration"]["nanoseconds"] == f[-1][0] - f[0][0]
    with AnyReader([tmp_path / "b"], default_typestore=STORE) as reader:  # the stamps, in the messages
        clocks = [reader.deserialize(raw, c.msgtype).clock for c, _, raw in reader.messages()]
    got = sorted(c.sec * 10**9 + c.nanosec for c in clocks)
    assert got == sorted(stamps)


def test_a_recovered_bag_keeps_the_contiguous_files(tmp_path):
    """A recorder killed mid-file: recover rewrites the cut file from its log times, which stay in order."""
    bag = tmp_path / "b"
    w = write(bag, late_arrivals(3, n=400), close=False)
    w._stream.flush()
    w._stream.close()  # killed: no summary, no metadata
    recover(bag)
    logs = [t for f in per_file(bag) for t, _ in f]
    assert logs == sorted(logs) and logs


def _file_records(path) -> tuple[dict[str, dict[str, str]], list[tuple[str, dict[str, str]]]]:
    """(topic -> channel metadata, [(name, metadata record)]) of one MCAP file, read with mcap."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        channels = {c.topic: dict(c.metadata) for c in reader.get_summary().channels.values()}
        f.seek(0)
        records = [(m.name, dict(m.metadata)) for m in make_reader(f).iter_metadata()]
    return channels, records


def test_every_file_carries_what_rosbag2s_mcap_plugin_writes(tmp_path):
    """Each split file on its own (`ros2 bag info x_1.mcap`, `ros2 bag reindex`): the channels' type hash
    and offered QoS, and the "rosbag2" metadata record with the ROS distro (mcap_storage.cpp); also
    in a file that recover rewrote."""
    bag = tmp_path / "b"
    w = write(bag, late_arrivals(1, n=300), close=False)
    w._stream.flush()
    w._stream.close()  # killed in its third file
    recover(bag)
    files = sorted(bag.glob("*.mcap"))
    assert len(files) == 3
    for path in files:
        channels, records = _file_records(path)
        assert records == [("rosbag2", {"ROS_DISTRO": "jazzy"})], path.name
        if path != files[-1]:  # the cut one was cut before its first chunk: no channel survived in it
            assert channels["/clock"]["topic_type_hash"] == STORE.hash_rihs01(CLOCK), path.name
            assert "offered_qos_profiles" in channels["/clock"]
