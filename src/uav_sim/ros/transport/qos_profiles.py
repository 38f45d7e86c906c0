"""rclpy QoSProfile objects for the specs of uav_msgs_py.qos (built once per topic kind)."""

from __future__ import annotations

from functools import cache

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from uav_msgs_py.qos import QosSpec, qos_for, reader_qos


@cache
def to_profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy[spec.history.upper()], depth=spec.depth,
                      reliability=ReliabilityPolicy[spec.reliability.upper()],
                      durability=DurabilityPolicy[spec.durability.upper()])


def profile_for(topic: str, steps: int | None = None) -> QoSProfile:
    """The rclpy QoS profile of a project topic (in a mission of `steps` steps)."""
    return to_profile(qos_for(topic, steps))


def reader_profile(profile: QoSProfile) -> QoSProfile:
    """A subscription's profile of a writer's: its history READER_DEPTH deep (uav_msgs_py.qos.reader_qos),
    so a second process's flood cannot push the owner's samples out before they are taken."""
    spec = QosSpec(profile.history.name.lower(), profile.depth, profile.reliability.name.lower(),
                   profile.durability.name.lower())
    return to_profile(reader_qos(spec))
