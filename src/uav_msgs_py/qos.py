"""QoS of every topic, as plain data: reliable, volatile, deep history, so no step is lost.

Lockstep mode needs every message of every step (a lost one would stall the step), and
the recorder may fall behind under load. A reliable writer can resend a sample only
while it is in its history, so a mission's topics keep the whole mission (one message a
step), at least DATA_DEPTH and at most MAX_DEPTH: in realtime, where nothing slows the
nodes down for the recorder, an overloaded machine (24 UAVs on 2 cores) lost samples of
the first two seconds that were not repaired before a history of 1000 rolled over; with
the whole mission kept, the repairs arrive and the bag is whole. Realtime mode uses the
same profiles. The ROS adapters turn a spec into an rclpy QoSProfile
(uav_sim.ros.transport.qos_profiles); the recorder writes it into the bag's metadata.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from uav_msgs_py.topics import CLOCK, DROPPED, PARTS

DATA_DEPTH = 1000
MAX_DEPTH = 10_000  # 100 s at 100 Hz; a recorder further behind than this can still lose samples
# a reader's history, whatever its writers' depth: every writer of a (keyless) topic shares it,
# a second process's flood included, so it holds 10 s of a 1000-a-second flood before an owner's
# sample can be pushed out untaken (the readers also take their backlog at once: intra_process)
READER_DEPTH = MAX_DEPTH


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
# control topics (a few messages a mission): transient-local, so a late joiner hears them
CONTROL_QOS = {DROPPED: QosSpec("keep_last", 10, "reliable", "transient_local"),
               PARTS: QosSpec("keep_last", 100, "reliable", "transient_local")}


def reader_qos(spec: QosSpec) -> QosSpec:
    """The QoS a project reader asks for, of a writer's spec: the same, READER_DEPTH deep (keep_last).
    Depth is no part of QoS matching, so readers and writers still match whatever they offer."""
    if spec.history != "keep_last" or spec.depth >= READER_DEPTH:
        return spec
    return QosSpec(spec.history, READER_DEPTH, spec.reliability, spec.durability)


def history_depth(steps: int) -> int:
    """History of a mission of `steps` steps: all of it, within DATA_DEPTH..MAX_DEPTH."""
    return min(max(DATA_DEPTH, steps + 1), MAX_DEPTH)


def qos_for(topic: str, steps: int | None = None) -> QosSpec:
    """The QoS of a project topic (of a mission of `steps` steps; None: the default depth)."""
    if topic in CONTROL_QOS:
        return CONTROL_QOS[topic]
    spec = CLOCK_QOS if topic == CLOCK else DATA_QOS
    if steps is None:
        return spec
    return QosSpec(spec.history, history_depth(steps), spec.reliability, spec.durability)
