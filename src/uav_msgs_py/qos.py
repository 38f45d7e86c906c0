"""QoS of every topic, as plain data: reliable, volatile, deep history, so no step is lost.

Lockstep mode needs every message of every step (a lost one would stall the step), and
the recorder may fall a few hundred steps behind under load; a history of 1000 keeps
reliable delivery lossless through that. Realtime mode uses the same profiles. The ROS
adapters turn a spec into an rclpy QoSProfile (uav_sim.ros.qos_profiles); the recorder
writes it into the bag's metadata.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from uav_msgs_py.topics import CLOCK

DATA_DEPTH = 1000


@dataclass(frozen=True)
class QosSpec:
    history: str  # keep_last | keep_all
    depth: int
    reliability: str  # reliable | best_effort
    durability: str  # volatile | transient_local

    def as_dict(self) -> dict:
        return asdict(self)


DATA_QOS = QosSpec("keep_last", DATA_DEPTH, "reliable", "volatile")
CLOCK_QOS = QosSpec("keep_last", DATA_DEPTH, "reliable", "volatile")


def qos_for(topic: str) -> QosSpec:
    """The QoS of a project topic."""
    return CLOCK_QOS if topic == CLOCK else DATA_QOS
