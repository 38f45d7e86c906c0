"""What a bag reader accepts of a recorded message: the checks the nodes make, and the step rules of a bag.

The recorder writes whatever it hears, whoever sent it (a second publisher, a forged name,
garbage). The analysis must read only what the mission's nodes would have used, so each
recorded message passes the checks of uav_msgs_py.validation that the nodes run on their
inputs (sender, sizes, finite values, physical bounds) and these rules of a finished mission:

- its step (header stamp // dt) lies within the mission's steps 0..K: "future_step" past K
  (validation.check_step, as the nodes reject steps the clock cannot have reached), and
  "before_start" for a negative stamp;
- a consensus estimate or the leader's reference must follow from its sender's last accepted
  message (validation.KinematicTrack, the nodes' second line against forgery): "kinematic";
- the first accepted message of a step wins; a later one is "duplicate_step". Each owner
  publishes a step once, and a lockstep node computes as soon as it holds a step's inputs,
  so the first message is the one the mission flew on. Last-wins would let anyone rewrite a
  step after the fact by publishing late.

The rejected messages are counted per topic and reason (BagRecord.rejected).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from uav_msgs_py import cdr
from uav_msgs_py.fields import correction_arrays, odometry_to_state, point_array, vector_arrays
from uav_msgs_py.topics import LEADER_CORRECTION, LEADER_DESIRED, LEADER_REFERENCE, UAV_KINDS
from uav_msgs_py.validation import (
    BOUNDS,
    check_extent,
    check_frame,
    check_sender,
    check_state,
    check_step,
    check_vector,
)

BEFORE_START = "before_start"
DUPLICATE_STEP = "duplicate_step"
VALUE_REASONS = ("non_finite", "out_of_bounds")  # the owner's own values gone bad: a run that blew up
STATUS_BOUND = 1000  # QP status codes are small integers (uav_reference_ctrl.qp)


def _within(values: Any, limit: float) -> str | None:
    """None when every |value| <= limit, else non_finite / out_of_bounds (as validation names them)."""
    vals = [float(v) for v in values]
    if all(abs(v) <= limit for v in vals):
        return None
    return "non_finite" if not all(map(math.isfinite, vals)) else "out_of_bounds"


def check_value(kind: str, msg: Any, world_twist: bool = False) -> tuple[str | None, Any]:
    """(reason or None, the value read_bag stores) of a deserialized message of a topic kind
    (world_twist: a state recorded before the body-twist convention, fields.odometry_to_state)."""
    if kind == "state":
        s = odometry_to_state(msg, world_twist)
        return check_state(s), s
    if kind == "desired":
        p = point_array(msg)
        return _within(p, BOUNDS.position_m), p
    if kind == "maxdist":
        zeta, _, _ = vector_arrays(msg)
        return check_extent(zeta), zeta
    if kind == "leader_correction":
        reason = _correction_reason(*vector_arrays(msg))
        return reason, (None if reason else correction_arrays(msg))
    xi, dxi, ddxi = vector_arrays(msg)  # consensus, leader_desired, leader_reference
    return check_vector(xi, dxi, ddxi), (xi, dxi, ddxi)


def _sender_reason(msg: Any, kind: str, owner: str, world_twist: bool) -> str | None:
    """A state names its sender in child_frame_id, its pose in "world" (before the body-twist
    convention: both frame ids the sender); any other message in header.frame_id."""
    if kind != "state":
        return check_sender(msg.header.frame_id, owner)  # exact: "uav_2\0" is not uav_2
    frame = msg.header.frame_id
    return check_sender(msg.child_frame_id, owner) or (check_sender(frame, owner) if world_twist
                                                       else check_frame(frame))


def check_message(msg: Any, kind: str, owner: str, dt_ns: int, K: int,
                  filled: Callable[[int], bool], world_twist: bool = False) -> tuple[str | None, int, Any]:
    """(reason or None, step, value) of one recorded message; `filled`: is its step taken already
    (a callable of the step, asked only once the step is known to be in range); world_twist:
    the bag's states are of the convention before the body twist (check_value)."""
    stamp = msg.header.stamp
    k = (stamp.sec * 1_000_000_000 + stamp.nanosec) // dt_ns
    reason = _sender_reason(msg, kind, owner, world_twist)
    if reason is None:
        reason = check_step(k, K) or (BEFORE_START if k < 0 else None)
    if reason is None and filled(k):
        reason = DUPLICATE_STEP
    if reason is not None:
        return reason, k, None
    reason, value = check_value(kind, msg, world_twist)
    return reason, k, value


_LEADER_KINDS = {LEADER_DESIRED: "leader_desired", LEADER_REFERENCE: "leader_reference",
                 LEADER_CORRECTION: "leader_correction"}


def kind_of(topic: str) -> str | None:
    """The kind read_bag reads a topic as (state, consensus, ..., leader_reference), or None."""
    kind = _LEADER_KINDS.get(topic)
    if kind is None and topic.startswith("/uav_"):
        kind = topic.rsplit("/", 1)[-1]
    return kind if kind in UAV_KINDS or kind in _LEADER_KINDS.values() else None


def _correction_reason(pos: Any, vel: Any, eff: Any) -> str | None:
    if len(pos) != 7 or len(vel) != 7 or len(eff) not in (0, 7):
        return "wrong_size"
    return _within(pos[:6], BOUNDS.acceleration_m_s2) or _within(vel[:6], BOUNDS.acceleration_m_s2) \
        or _within(pos[6:], STATUS_BOUND)


def check_serialized(data: bytes, kind: str, owner: bytes, dt_ns: int, K: int,
                     filled: Callable[[int], bool], read: Callable[[bytes], tuple] = cdr.decode_vector_values
                     ) -> tuple[str | None, int]:
    """(reason or None, step) of a serialized message, by check_message's rules, without
    deserializing it into a message object (the recorder's count of the owner's messages:
    a few microseconds). `read`: a vector decoder (a cdr.VectorReader of the topic)."""
    try:
        k = cdr.stamp_ns(data) // dt_ns
        if cdr.sender(data, kind == "state") != owner:
            return "unexpected_sender", k
        reason = check_step(k, K) or (BEFORE_START if k < 0 else None)
        if reason is None and filled(k):
            reason = DUPLICATE_STEP
        if reason is not None:
            return reason, k
        if kind == "state":
            return check_state(cdr.decode_odometry(data)[2]), k
        if kind == "desired":
            return _within(cdr.decode_point(data)[1], BOUNDS.position_m), k
        _, a, b, c = read(data)
    except cdr.CdrError:
        return "wrong_size", -1
    if kind == "maxdist":
        return check_extent(a), k
    if kind == "leader_correction":
        return _correction_reason(a, b, c), k
    return check_vector(a, b, c), k


KINEMATIC_KINDS = ("consensus", "leader_reference")  # the streams the UAV nodes check kinematically


def kinematic_tracks(s: Any, topics: Any) -> dict[str, Any]:
    """topic -> the nodes' kinematic check of a consensus input (uav_node: KinematicTrack seeded with
    the step-0 estimate the scenario gives everyone), for the topics of KINEMATIC_KINDS."""
    import numpy as np

    from uav_msgs_py.validation import KinematicTrack
    from uav_sim.core.kinematics import kinematic_limits

    limits = kinematic_limits(s)
    xi0, dxi0, _ = s.reference.sample(np.zeros(1))
    tracks = {}
    for topic, kind in topics:
        if kind in KINEMATIC_KINDS:
            tracks[topic] = KinematicTrack(limits)
            if kind == "leader_reference":
                tracks[topic].seed(0, xi0[0], dxi0[0])
            else:
                tracks[topic].seed(0, s.reference.start, np.zeros(6))
    return tracks
