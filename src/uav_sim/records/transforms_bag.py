"""The /tf a recorder writes into the bag: world -> uav_i and world -> reference.

Derived from what the bag records and read_bag would take (the owner's accepted messages),
with the same stamps: world -> uav_i from each /uav_i/state's pose (position and the
attitude quaternion as sent), world -> reference from each /leader/reference (the
controlled frame xi_c, its Z-Y-X angles as a quaternion). PyPI has no tf2_msgs wheel, so
the graph cannot publish /tf live; in the bag, Foxglove, RViz (through `ros2 bag play`) and
tf2 find every UAV's frame and the reference frame.
"""

from __future__ import annotations

from uav_msgs_py import cdr
from uav_msgs_py.topics import LEADER_REFERENCE, WORLD_FRAME, uav_name, uav_topic
from uav_msgs_py.transforms import REFERENCE_FRAME, STAMP_OFFSET, TF_TOPIC, TF_TYPE, TransformWriter

__all__ = ["STAMP_OFFSET", "TF_QOS", "TF_TOPIC", "TF_TYPE", "TransformsOfMessages"]

# what tf2_ros's TransformBroadcaster offers (reliable, volatile, keep last 100), in rosbag2's form
_INFINITE = {"sec": 9223372036, "nsec": 854775807}
TF_QOS = [{"avoid_ros_namespace_conventions": False, "deadline": dict(_INFINITE), "depth": 100,
           "durability": "volatile", "history": "keep_last", "lifespan": dict(_INFINITE),
           "liveliness": "automatic", "liveliness_lease_duration": dict(_INFINITE), "reliability": "reliable"}]


class TransformsOfMessages:
    """The /tf message of a recorded state or reference (None for any other topic)."""

    def __init__(self, n: int):
        self._state = {uav_topic(i, "state"): TransformWriter(WORLD_FRAME, uav_name(i)) for i in range(n)}
        self._reference = TransformWriter(WORLD_FRAME, REFERENCE_FRAME)

    def of(self, topic: str, data: bytes | memoryview) -> bytes | None:
        """TFMessage bytes for one accepted message of `topic`, stamped as it is; None when the
        topic has no frame or the message does not decode (it is then no one's transform)."""
        try:
            writer = self._state.get(topic)
            if writer is not None:
                pose = cdr.odometry_pose(data)
                return writer.encode(cdr.stamp_ns(data), pose[:3], pose[3:])
            if topic == LEADER_REFERENCE:
                return self._reference.encode_euler(cdr.stamp_ns(data), cdr.decode_vector(data)[1])
        except (cdr.CdrError, IndexError):
            return None
        return None

    def of_batch(self, topic: str, batch: list[bytes]) -> list[bytes]:
        """of() for every message of a batch, in order, leaving out those without a transform."""
        if topic not in self._state and topic != LEADER_REFERENCE:
            return []
        return [m for m in (self.of(topic, d) for d in batch) if m is not None]
