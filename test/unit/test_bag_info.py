"""`uav-formation bag info`: the `ros2 bag info` block of a bag (rosbag2_py's format_bag_meta_data),
checked against what rosbags reads from the same bag, and hostile metadata as one line of error."""

from __future__ import annotations

import json
import random
import time

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from conftest import run_cli
from uav_sim.records.bag_info import format_info, format_size, read_info
from uav_sim.records.gaps import write_gaps
from uav_sim.records.splitbag import SplitBagWriter, Topic

MS = 10_000_000
STORE = get_typestore(Stores.ROS2_JAZZY)
JOINTS = "sensor_msgs/msg/JointState"


def joints_topic(name: str) -> Topic:
    msgdef, _ = STORE.generate_msgdef(JOINTS, ros_version=2)
    return Topic(name, JOINTS, msgdef, STORE.hash_rihs01(JOINTS), [])


def at(t_ns: int) -> bytes:
    """An empty JointState stamped t_ns."""
    Time, Header = STORE.types["builtin_interfaces/msg/Time"], STORE.types["std_msgs/msg/Header"]
    msg = STORE.types[JOINTS](header=Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="uav_1"),
                              name=[], position=np.zeros(0), velocity=np.zeros(0), effort=np.zeros(0))
    return bytes(STORE.serialize_cdr(msg, JOINTS))


@pytest.fixture
def utc(monkeypatch):
    """Local time is UTC here, as rosbag2 prints local time."""
    monkeypatch.setenv("TZ", "UTC")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def _bag(path, counts: dict[str, int], split_s: float = 0.5):
    """A bag of JointState topics, topic -> number of messages 10 ms apart from t = 0."""
    w = SplitBagWriter(path, split_s=split_s)
    for name in counts:
        w.add_topic(joints_topic(name))
    for k in range(max(counts.values())):
        for name, n in counts.items():
            if k < n:
                w.write(name, k * MS, at(k * MS))
    w.close()
    return path


def test_the_block_is_rosbag2s_and_agrees_with_rosbags(tmp_path, utc):
    bag = _bag(tmp_path / "b", {"/uav_1/consensus": 120, "/uav_2/consensus": 80})
    write_gaps(bag, {"uav_2": [(80, 119)]})
    info = read_info(bag)
    with Reader(bag) as r:
        assert info.message_count == r.message_count == 200
        assert {t.name: t.count for t in info.topics} == {c.topic: c.msgcount for c in r.connections}
        assert info.files == sorted(p.name for p in bag.glob("*.mcap")) and len(info.files) == 3  # 0.5 s splits
        assert info.ros_distro == r.ros_distro
        assert info.start_ns == r.start_time and info.start_ns + info.duration_ns == r.end_time - 1
    text = format_info(info).splitlines()
    assert text[0] == "" and text[1] == f"Files:             {info.files[0]}"
    assert text[2] == f"                   {info.files[1]}"
    assert f"Bag size:          {format_size(sum((bag / f).stat().st_size for f in info.files))}" in text
    assert "Storage id:        mcap" in text and "ROS Distro:        jazzy" in text
    assert "Duration:          1.190s" in text
    assert "Start:             Jan  1 1970 00:00:00.000 (0.000)" in text
    assert "End:               Jan  1 1970 00:00:01.190 (1.190)" in text
    assert "Messages:          200" in text
    first = text.index("Topic information: Topic: /uav_1/consensus | Type: sensor_msgs/msg/JointState | "
                       "Count: 120 | Serialization Format: cdr")
    assert text[first + 1] == ("                   Topic: /uav_2/consensus | Type: sensor_msgs/msg/JointState | "
                               "Count: 80 | Serialization Format: cdr")
    assert text[first + 2:first + 4] == ["Service:           0", "Service information:"]
    assert text[-1] == "Gaps:              uav_2: steps 80-119"


@pytest.mark.parametrize("n, want", [(0, "0 B"), (1023, "1023 B"), (1024, "1.0 KiB"), (1536, "1.5 KiB"),
                                     (5 * 2**20 + 2**19, "5.5 MiB"), (3 * 2**30, "3.0 GiB")])
def test_sizes_as_rosbag2_prints_them(n, want):
    assert format_size(n) == want


def test_sizes_against_the_unit_rule_on_random_values():
    rng = random.Random(3)
    for _ in range(500):
        n = rng.randrange(0, 2**45)
        value, unit = format_size(n).split()
        power = ["B", "KiB", "MiB", "GiB", "TiB"].index(unit)
        assert power == 0 or 1.0 <= float(value) < 1024.05
        assert abs(float(value) * 1024**power - n) <= 0.05 * 1024**power + 1


def test_cli_block_topic_names_and_json(tmp_path, capsys, utc):
    bag = _bag(tmp_path / "b", {"/uav_1/state": 3, "/clock": 5})
    code, out, _ = run_cli(["bag", "info", str(bag)], capsys)
    assert code == 0 and "Messages:          8" in out
    code, out, _ = run_cli(["bag", "info", str(bag), "-t"], capsys)
    assert code == 0 and out.splitlines() == ["/uav_1/state", "/clock"]
    code, out, _ = run_cli(["bag", "info", str(bag), "--json"], capsys)
    doc = json.loads(out)
    assert code == 0 and doc["message_count"] == 8 and doc["topics"][1]["name"] == "/clock"
    assert doc["topics"][0]["type_hash"].startswith("RIHS01_")


@pytest.mark.parametrize("text, message", [
    ("a: &a [1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
     "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n", "alias"),
    ("[" * 5000 + "]" * 5000, "nested deeper"),
    ("rosbag2_bagfile_information: 3\n", "no rosbag2_bagfile_information"),
    ("rosbag2_bagfile_information:\n  message_count: many\n", "message_count is not an integer"),
    ("rosbag2_bagfile_information:\n  topics_with_message_count:\n  - topic_metadata: {type: x}\n",
     "a topic without a name"),
])
def test_hostile_metadata_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    bag = tmp_path / "b"
    bag.mkdir()
    (bag / "metadata.yaml").write_text(text)
    code, _, err = run_cli(["bag", "info", str(bag)], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_not_a_bag_is_exit_2(tmp_path, capsys):
    code, _, err = run_cli(["bag", "info", str(tmp_path / "nothing")], capsys)
    assert code == 2 and "not a bag directory" in err
