"""The bag writer takes anything: absurd stamps, oversized messages, floods, a dead writer process.

A message that cannot be written as it is gets the receive time as its log time, or is
counted and skipped; the bag is always closed and readable with rosbags and mcap.
"""

from __future__ import annotations

import io
import os
import signal
import struct
import time

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from uav_sim.records import bag_process
from uav_sim.records.bag_process import MAX_MESSAGE_BYTES, PipedBagWriter
from uav_sim.records.splitbag import METADATA, SplitBagWriter, Topic

STORE = get_typestore(Stores.ROS2_JAZZY)
JOINTS = "sensor_msgs/msg/JointState"
TOPIC = "/uav_2/consensus"
QOS = [{"avoid_ros_namespace_conventions": False, "deadline": {"sec": 0, "nsec": 0}, "depth": 10,
        "durability": "volatile", "history": "keep_last", "lifespan": {"sec": 0, "nsec": 0},
        "liveliness": "automatic", "liveliness_lease_duration": {"sec": 0, "nsec": 0}, "reliability": "reliable"}]
MS = 10_000_000


def joints_topic(name: str = TOPIC) -> Topic:
    msgdef, _ = STORE.generate_msgdef(JOINTS, ros_version=2)
    return Topic(name, JOINTS, msgdef, STORE.hash_rihs01(JOINTS), QOS)


def joints(sec: int, nsec: int = 0, n: int = 6) -> bytes:
    """A consensus-like JointState of 6 joints with n positions and velocities, stamped (sec,
    nsec) as given (however absurd)."""
    Time, Header = STORE.types["builtin_interfaces/msg/Time"], STORE.types["std_msgs/msg/Header"]
    msg = STORE.types[JOINTS](header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id="uav_2"),
                              name=["x"] * 6, position=np.zeros(n), velocity=np.zeros(n), effort=np.zeros(0))
    return bytes(STORE.serialize_cdr(msg, JOINTS))


TEMPLATE = bytearray(joints(0))


def at(t_ns: int) -> bytes:
    """A well-formed message stamped t_ns (the template with its stamp set)."""
    struct.pack_into("<iI", TEMPLATE, 4, *divmod(t_ns, 10**9))
    return bytes(TEMPLATE)


def piped(bag, max_log_ns: int = 10 * 10**9) -> PipedBagWriter:
    w = PipedBagWriter(bag, 1.0, max_log_ns=max_log_ns)
    w.add_topic(joints_topic())
    w.open_first()
    return w


def read_back(bag) -> list[int]:
    """Log times of every message, read with rosbags (each must deserialize) and checked against mcap."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    times = []
    with AnyReader([bag], default_typestore=STORE) as reader:
        for conn, t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            times.append(t)
    via_mcap = []
    for path in sorted(bag.glob("*.mcap")):
        with open(path, "rb") as f:
            via_mcap += [m.log_time for _, _, m in make_reader(f).iter_messages()]
    assert sorted(via_mcap) == sorted(times)
    return times


BAD_STAMPS = [((-2**31, 0), "negative_stamp"), ((2**31 - 1, 0), "future_stamp"),
              ((2**31 - 1, 2**32 - 1), "future_stamp"), ((0, 2**32 - 1), "bad_nanosec"), ((-1, 999), "negative_stamp")]


def test_absurd_stamps_are_written_at_the_receive_time_and_counted(tmp_path):
    bag = tmp_path / "bag"
    w = piped(bag)
    clean = [k * MS for k in range(300)]  # 3 s: three split files
    for k, t in enumerate(clean):
        w.write_stamped(TOPIC, [at(t)], 4)
        if k in (50, 120, 180, 250, 251):  # a foreign publisher's stamp among them
            assert w.write_stamped(TOPIC, [joints(*BAD_STAMPS[(50, 120, 180, 250, 251).index(k)][0])], 4) == 1
    w.write(TOPIC, -2**63, at(0))  # the direct form checks the log time too
    w.write(TOPIC, 2**64 + 5, at(0))
    assert w.write_stamped(TOPIC, [b"\0\1\0\0", at(clean[-1])], 4) == 1  # too short to hold a stamp, then a good one
    w.close()
    assert (bag / METADATA).is_file() and w.error is None
    times = read_back(bag)
    assert len(times) == len(clean) + 8
    assert sorted(p.name for p in bag.glob("*.mcap")) == ["bag_0.mcap", "bag_1.mcap", "bag_2.mcap"]
    assert all(0 <= t <= clean[-1] for t in times)  # the bad ones at the newest time recorded before them
    assert sorted(set(times) - set(clean)) == []
    assert w.retimed == {TOPIC: {"negative_stamp": 3, "future_stamp": 3, "bad_nanosec": 1}}
    assert w.skipped == {TOPIC: {"no_stamp": 1}}


def test_an_oversized_message_is_counted_and_skipped(tmp_path):
    bag = tmp_path / "bag"
    w = piped(bag)
    huge = joints(0, 5 * MS, n=10**6)  # a million positions and velocities: 16 MB
    assert len(huge) > MAX_MESSAGE_BYTES
    for k in range(100):
        w.write_stamped(TOPIC, [at(k * MS)], 4)
        if k == 10:
            w.write_stamped(TOPIC, [huge], 4)
            w.write(TOPIC, k * MS, huge)
    w.write_stamped(TOPIC, [bytes(MAX_MESSAGE_BYTES + 1)], 4)
    w.close()
    assert read_back(bag) == [k * MS for k in range(100)]
    assert w.skipped == {TOPIC: {"oversize": 3}} and w.retimed == {}


@pytest.mark.slow  # about 5 s, most of it reading the 10,000 back
def test_a_flood_of_ten_thousand_messages_in_one_second_is_written_whole(tmp_path):
    bag = tmp_path / "bag"
    w = piped(bag)
    times = sorted(int(t) for t in np.random.default_rng(0).integers(0, 10**9, 10_000))
    data = [at(t) for t in times]
    t0 = time.monotonic()
    for d in data:
        w.write_stamped(TOPIC, [d], 4)
    handed_over = time.monotonic() - t0
    w.close()
    assert read_back(bag) == times
    assert w.skipped == {} and w.retimed == {}
    assert handed_over < 1.0  # the recorder's side keeps up with the flood (about 0.05 s measured)


def test_a_writer_process_that_dies_still_leaves_a_closed_readable_bag(tmp_path):
    bag = tmp_path / "bag"
    w = piped(bag)
    for k in range(2000):
        w.write_stamped(TOPIC, [at(k * MS // 10)], 4)
    w.flush()
    time.sleep(0.5)  # let it write what it was sent
    os.kill(w._proc.pid, signal.SIGKILL)
    w._proc.wait(timeout=10)
    for k in range(2000, 4000):  # never raises: counted and skipped, not the messages' fault
        assert w.write_stamped(TOPIC, [at(k * MS // 10)], 4) == 0
    w.close()
    assert w.error and "bag writer" in w.error and "\n" not in w.error
    assert (bag / METADATA).is_file()
    got = read_back(bag)
    assert got == [k * MS // 10 for k in range(len(got))]
    assert w.skipped[TOPIC]["writer_failed"] >= 2000


def frames(messages: list[tuple[int, int, bytes]]) -> bytes:
    head = struct.Struct("<HqI")
    out = [head.pack(i, t, len(d)) + d for i, t, d in messages]
    return b"".join(out) + head.pack(0xFFFF, 0, 0)


def test_the_writer_process_counts_and_skips_what_its_writer_refuses(tmp_path, monkeypatch):
    bag = tmp_path / "bag"
    import json
    from dataclasses import asdict

    config = json.dumps({"bag": str(bag), "split_s": 1.0, "topics": [asdict(joints_topic())]}).encode()
    real = SplitBagWriter.write

    def flaky(self, topic, t_ns, data):
        if t_ns == 7 * MS:
            raise OSError("No space left on device")
        real(self, topic, t_ns, data)

    monkeypatch.setattr(SplitBagWriter, "write", flaky)
    msgs = [(0, k * MS, at(k * MS)) for k in range(20)] + [(0, -5, at(0)), (3, 0, at(0))]  # bad time, bad index
    stream = io.BytesIO(struct.pack("<I", len(config)) + config + frames(msgs))
    say = io.BytesIO()
    assert bag_process.serve(stream, say) == 0
    lines = say.getvalue().decode().splitlines()
    assert lines[0] == "ready" and lines[1].startswith("closed ")
    skipped = json.loads(lines[1].split(" ", 2)[2])
    assert skipped == {TOPIC: {"OSError": 1, "ValueError": 1}, "?": {"IndexError": 1}}
    assert read_back(bag) == [k * MS for k in range(20) if k != 7]


def test_split_bag_writer_refuses_a_log_time_outside_uint64_and_stays_usable(tmp_path):
    w = SplitBagWriter(tmp_path / "bag", 1.0)
    w.add_topic(joints_topic())
    w.write(TOPIC, 0, at(0))
    for bad in (-1, 2**64):
        with pytest.raises(ValueError, match="log time"):
            w.write(TOPIC, bad, at(0))
    w.write(TOPIC, MS, at(MS))
    w.close()
    assert read_back(tmp_path / "bag") == [0, MS]


def test_a_writer_process_that_cannot_finish_the_bag_says_so_in_one_line(tmp_path, monkeypatch):
    import json
    from dataclasses import asdict

    bag = tmp_path / "bag"
    config = json.dumps({"bag": str(bag), "split_s": 1.0, "topics": [asdict(joints_topic())]}).encode()

    def broken(self):
        raise OSError("No space left on device\nsecond line")

    monkeypatch.setattr(SplitBagWriter, "close", broken)
    say = io.BytesIO()
    stream = io.BytesIO(struct.pack("<I", len(config)) + config + frames([(0, 0, at(0))]))
    assert bag_process.serve(stream, say) == 1
    lines = say.getvalue().decode().splitlines()
    assert lines == ["ready", "failed to finish the bag: OSError: No space left on device second line"]


def test_the_size_bound_is_far_above_the_largest_message_the_project_sends():
    from uav_msgs_py.markers import FormationMarkersWriter

    n = 200
    markers = FormationMarkersWriter(n, [(i, j) for i in range(n) for j in range(i + 1, min(n, i + 4))], "world")
    assert 20 * len(markers.buf) < MAX_MESSAGE_BYTES
