"""Recorder node: every project topic, as serialized messages, into a rosbag2 MCAP bag.

The bag directory holds metadata.yaml, one zstd-chunked .mcap (rosbags' writer, with
the message definitions and offered QoS of every topic) and scenario.yaml, the resolved
scenario the mission ran, so a bag scores on its own. Log times are the messages'
header stamps (mission time k dt), as `ros2 bag record --use-sim-time` would write them.
"""

from __future__ import annotations

import shutil
import struct
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from uav_msgs_py import convert
from uav_msgs_py.qos import qos_for
from uav_msgs_py.topics import RECORDER_NODE, RECORDER_PROGRESS, expected_messages, recorded_through
from uav_sim.plan import topic_types
from uav_sim.ros.message_types import message_class
from uav_sim.ros.node_params import mission_parameters
from uav_sim.ros.qos_profiles import profile_for

SCENARIO_FILE = "scenario.yaml"
_STAMP = struct.Struct("<iI")


def bag_qos(topic: str) -> Qos:
    """The rosbags form of the QoS the project offers on a topic."""
    q = qos_for(topic)
    zero = QosTime(0, 0)
    return Qos(QosHistory[q.history.upper()], q.depth, QosReliability[q.reliability.upper()],
               QosDurability[q.durability.upper()], zero, zero, QosLiveliness.AUTOMATIC, zero, False)


_LEN = struct.Struct("<I")


def header_frame_id(data: bytes | memoryview) -> str:
    """header.frame_id of a serialized message that starts with a std_msgs/Header (CDR string
    after the stamp: uint32 length including the NUL, then the bytes)."""
    (n,) = _LEN.unpack_from(data, 12)
    return bytes(data[16:16 + max(0, n - 1)]).decode("utf-8", "replace")


def header_stamp_ns(data: bytes | memoryview) -> int:
    """Stamp of a serialized project message: every type starts with a builtin Time.

    CDR: 4-byte encapsulation header, then int32 sec, uint32 nanosec (little endian for
    the 0x0001 encapsulation every Fast DDS on x86/arm writes).
    """
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


class RecorderNode(Node):
    role = "recorder"

    def __init__(self, name: str = RECORDER_NODE, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.scenario, self.mode, scenario_file = mission_parameters(self)
        self.declare_parameter("bag", "")
        self.bag = Path(self.get_parameter("bag").value)
        self.topics = topic_types(self.scenario, self.mode)
        typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.bag, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        shutil.copyfile(scenario_file, self.bag / SCENARIO_FILE)
        self.counts = {t: 0 for t in self.topics}
        # topics with one owner: messages from anyone else are recorded (evidence) but do not
        # count towards a complete bag
        from uav_msgs_py.topics import CLOCK, DIAGNOSTICS, MARKERS, expected_sender

        self._owner = {t: expected_sender(t) for t in self.topics if t not in (CLOCK, DIAGNOSTICS, MARKERS)}
        self.foreign: dict[str, int] = {}
        self._record_subs = []
        for topic, type_name in self.topics.items():
            conn = self.writer.add_connection(topic, type_name, typestore=typestore,
                                              offered_qos_profiles=[bag_qos(topic)])
            self._record_subs.append(self.create_subscription(
                message_class(type_name), topic, lambda data, c=conn, t=topic: self._on_message(c, t, data),
                profile_for(topic), raw=True))
        self.closed = False
        # lockstep: tell the clock how far the bag is, so reliable history never overflows
        self.progress_pub = None
        self._received = 0
        self._progress_k = -1
        if self.mode == "lockstep":
            from rosgraph_msgs.msg import Clock

            self.progress_pub = self.create_publisher(Clock, RECORDER_PROGRESS, profile_for(RECORDER_PROGRESS))
            self.dt_ns = convert.dt_ns(self.scenario.dt)

    def _on_message(self, conn, topic: str, data: bytes) -> None:
        if self.closed:
            return
        self.writer.write(conn, header_stamp_ns(data), data)
        owner = self._owner.get(topic)
        if owner is not None and header_frame_id(data) != owner:
            self.foreign[topic] = self.foreign.get(topic, 0) + 1
            return
        self.counts[topic] += 1
        self._received += 1
        if self.progress_pub is not None and self._received % 16 == 0:
            self.publish_progress()

    def publish_progress(self) -> None:
        k = min(recorded_through(t, c) for t, c in self.counts.items())
        if k > self._progress_k:
            self._progress_k = k
            self.progress_pub.publish(convert.clock_msg(k * self.dt_ns))

    def matched(self) -> bool:
        if self.progress_pub is not None and self.progress_pub.get_subscription_count() < 1:
            return False
        return all(s.get_publisher_count() >= 1 for s in self._record_subs)

    def complete(self) -> bool:
        """Every topic holds every message of a whole mission."""
        steps = self.scenario.steps
        return all(c >= expected_messages(t, steps, self.scenario.n) for t, c in self.counts.items())

    def close(self) -> None:
        """Finish the bag (idempotent): chunk index, summary, metadata.yaml."""
        if not self.closed:
            self.closed = True
            self.writer.close()

    def report(self) -> dict[str, Any]:
        return {"node": self.get_name(), "role": self.role, "bag": str(self.bag), "recorded": dict(self.counts),
                "foreign": dict(self.foreign)}
