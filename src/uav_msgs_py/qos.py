"""QoS profiles of every topic: reliable, volatile, deep history, so that no step is lost.

Lockstep mode needs every message of every step (a lost one would stall the step), and
the recorder may fall a few hundred steps behind under load; a history of 1000 keeps
reliable delivery lossless through that. Realtime mode uses the same profiles.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_DEPTH = 1000

DATA_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DATA_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DATA_DEPTH,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Control messages between orchestrator-side helpers and nodes (start, done): latched.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def profile_for(topic: str) -> QoSProfile:
    """The QoS profile of a project topic."""
    from uav_msgs_py.topics import CLOCK

    return CLOCK_QOS if topic == CLOCK else DATA_QOS


def describe(profile: QoSProfile) -> dict:
    """Plain-data view of a profile (for docs and bag metadata)."""
    return {"history": profile.history.name.lower(), "depth": profile.depth,
            "reliability": profile.reliability.name.lower(), "durability": profile.durability.name.lower()}
