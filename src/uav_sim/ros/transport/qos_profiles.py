"""rclpy QoSProfile objects for the specs of uav_msgs_py.qos (built once per topic kind)."""

from __future__ import annotations

from functools import cache

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from uav_msgs_py.qos import QosSpec, qos_for


@cache
def to_profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy[spec.history.upper()], depth=spec.depth,
                      reliability=ReliabilityPolicy[spec.reliability.upper()],
                      durability=DurabilityPolicy[spec.durability.upper()])


def profile_for(topic: str, steps: int | None = None) -> QoSProfile:
    """The rclpy QoS profile of a project topic (in a mission of `steps` steps)."""
    return to_profile(qos_for(topic, steps))
