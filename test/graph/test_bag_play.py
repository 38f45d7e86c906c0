"""`uav-formation bag play`: a recorded bag back on its topics, with its recorded QoS, heard by a
subscriber in another process as it was recorded (every message, in order, byte for byte)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from conftest import domain_env, foreign_publisher, heard_messages, listener_program, run_cli, run_cli_process
from uav_msgs_py.transforms import TF_TOPIC as TF
from uav_msgs_py.transforms import TF_TYPE, TransformWriter
from uav_sim.records.splitbag import SplitBagWriter, Topic
from uav_sim.records.transforms_bag import TF_QOS
from uav_sim.ros.nodes.recorder import bag_qos

pytestmark = [pytest.mark.ros]

STORE = get_typestore(Stores.ROS2_JAZZY)
JOINTS = "sensor_msgs/msg/JointState"
TOPIC = "/uav_1/consensus"
N = 60
TF_MESSAGES = 5

LISTENER = listener_program("sensor_msgs.msg.JointState",
                            "[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, list(msg.position)]",
                            "QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)")


def _bag(path, with_tf: bool = False):
    """N consensus messages of uav_1, 10 ms apart, x = k / 10, as the recorder writes them."""
    msgdef, _ = STORE.generate_msgdef(JOINTS, ros_version=2)
    w = SplitBagWriter(path, split_s=0.25)
    w.add_topic(Topic(TOPIC, JOINTS, msgdef, STORE.hash_rihs01(JOINTS), bag_qos(TOPIC)))
    if with_tf:  # what the recorder adds: /tf, whose type PyPI's ROS wheels do not have
        tf_def, _ = STORE.generate_msgdef(TF_TYPE, ros_version=2)
        w.add_topic(Topic(TF, TF_TYPE, tf_def, STORE.hash_rihs01(TF_TYPE), TF_QOS))
    Time, Header = STORE.types["builtin_interfaces/msg/Time"], STORE.types["std_msgs/msg/Header"]
    for k in range(N):
        t = k * 10_000_000
        msg = STORE.types[JOINTS](header=Header(stamp=Time(sec=0, nanosec=t), frame_id="uav_1"), name=["x"] * 6,
                                  position=np.full(6, k / 10), velocity=np.zeros(6), effort=np.zeros(0))
        w.write(TOPIC, t, bytes(STORE.serialize_cdr(msg, JOINTS)))
    if with_tf:
        tf = TransformWriter("world", "uav_1")
        for k in range(TF_MESSAGES):
            w.write(TF, k * 10_000_000, tf.encode(k * 10_000_000, (k, 0, 0), (0, 0, 0, 1)))
    w.close()
    return path


@pytest.mark.slow
def test_a_played_bag_is_heard_whole_in_order_by_another_process(ros_domain, tmp_path):
    bag, heard = _bag(tmp_path / "bag", with_tf=True), tmp_path / "heard.json"
    with foreign_publisher(LISTENER, ros_domain, str(heard), TOPIC) as domain:
        play = ["bag", "play", bag, "--rate", "4", "--wait-for-subscribers", "1", "--delay", "0.5", "--domain", domain]
        r = run_cli_process(play, timeout=60,
                            env=domain_env(domain))
        tf_here = importlib.util.find_spec("tf2_msgs") is not None
        assert r.code == 0 and f"published {N + TF_MESSAGES * tf_here} messages" in r.err, r.err
        assert tf_here or f"not playing {TF} ({TF_TYPE} is not installed here)" in r.err, r.err
        got = heard_messages(heard, N)
    assert [t for t, _ in got] == [k * 10_000_000 for k in range(N)]  # every message, in order
    assert [p[0] for _, p in got] == pytest.approx([k / 10 for k in range(N)], abs=0)


@pytest.mark.parametrize("extra, message", [(["--rate", "0"], "--rate"), (["--rate", "nan"], "--rate"),
                                            (["--delay", "-1"], "--delay"), (["--topics", "/nope"], "none of /nope"),
                                            (["--wait-for-subscribers", "-1"], "--wait-for-subscribers")])
def test_bad_play_options_are_one_line_and_exit_2(tmp_path, capsys, extra, message):
    bag = _bag(tmp_path / "bag")
    r = run_cli(["bag", "play", str(bag), *extra], capsys)  # refused before any node is made
    assert r.code == 2 and message in r.err and len(r.err.strip().splitlines()) == 1, r.err


def test_not_a_bag_is_exit_2(tmp_path, capsys):
    r = run_cli(["bag", "play", str(tmp_path / "nothing")], capsys)
    assert r.code == 2 and "not a bag directory" in r.err
