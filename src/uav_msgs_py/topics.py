"""Topic and node names of the formation graph (pure Python, no ROS imports).

UAV i (1-based) lives under /uav_<i>/; the virtual leader under /leader/.

| topic                 | type                        | content                                              |
|-----------------------|-----------------------------|------------------------------------------------------|
| /uav_<i>/state        | nav_msgs/msg/Odometry       | true state (pose, world velocity, Euler-angle rates) |
| /uav_<i>/consensus    | sensor_msgs/msg/JointState  | frame estimate xi_i, xi_i', xi_i''                   |
| /uav_<i>/maxdist      | sensor_msgs/msg/JointState  | zeta_i = [d_max; d_min]                              |
| /uav_<i>/desired      | geometry_msgs/msg/PointStamped | desired position r_i^d                            |
| /leader/reference     | sensor_msgs/msg/JointState  | controlled reference xi_c, xi_c', xi_c''             |
| /leader/desired       | sensor_msgs/msg/JointState  | uncorrected reference xi_r, xi_r', xi_r''            |
| /leader/correction    | sensor_msgs/msg/JointState  | c_a (position), u_r (velocity), QP status (7th entry)|
| /clock                | rosgraph_msgs/msg/Clock     | simulated time (lockstep mode)                       |
| /formation/markers    | visualization_msgs/msg/MarkerArray | UAVs, desired positions, links, frame axes    |
| /tf (in the bag only) | tf2_msgs/msg/TFMessage      | world -> uav_<i>, world -> reference, per message    |
"""

from __future__ import annotations

ODOMETRY = "nav_msgs/msg/Odometry"
JOINT_STATE = "sensor_msgs/msg/JointState"
POINT_STAMPED = "geometry_msgs/msg/PointStamped"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"

UAV_KINDS = {"state": ODOMETRY, "consensus": JOINT_STATE, "maxdist": JOINT_STATE, "desired": POINT_STAMPED}
LEADER_REFERENCE = "/leader/reference"
LEADER_DESIRED = "/leader/desired"
LEADER_CORRECTION = "/leader/correction"
LEADER_TOPICS = {LEADER_REFERENCE: JOINT_STATE, LEADER_DESIRED: JOINT_STATE, LEADER_CORRECTION: JOINT_STATE}
CLOCK = "/clock"
# hidden (a '_' name part): lockstep back-pressure, the last step the recorder holds on every topic
RECORDER_PROGRESS = "/_recorder/progress"
DROPPED = "/_clock/dropped"  # lockstep: the nodes the clock gave up on (std_msgs/String, JSON)
PARTS = "/_mission/parts"  # a mission run in parts: each orchestrator announces its state (String, JSON)
# the clock runs at most this far ahead of the recorder: well inside the history depth of 1000, and
# small, because what a crashing node sent but the recorder had not yet received is lost with it
RECORDER_LAG_STEPS = 25
MARKERS = "/formation/markers"
DIAGNOSTICS = "/diagnostics"  # every mission node: received / rejected counts, extra publishers
DIAGNOSTICS_EVERY = 100  # steps between a node's diagnostics (and one at the last step)
MARKER_EVERY = 10  # one formation view every 10 steps (10 Hz of mission time at dt = 0.01 s)
WORLD_FRAME = "world"

LEADER_NODE = "virtual_leader"
CLOCK_NODE = "clock"
RECORDER_NODE = "recorder"
VIEW_NODE = "formation_view"

XI_NAMES = ("x", "y", "z", "alpha", "beta", "gamma")
ZETA_NAMES = ("d_max_x", "d_max_y", "d_max_z", "d_min_x", "d_min_y", "d_min_z")
CORRECTION_NAMES = ("c_x", "c_y", "c_z", "c_alpha", "c_beta", "c_gamma", "qp_status")


NAMESPACE_PATTERN = r"/?[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*"  # a ROS namespace (rcl's rules, no '~')


def ros_name(topic: str) -> str:
    """The name a node hands to rclpy for one of these topics: relative, so that the node's
    namespace (`run --namespace NS`, or `--ros-args -r __ns:=NS`) puts the whole mission under
    NS; without one it resolves to the topic itself. Everything else (bags, keys, the owner
    check) uses the names above: a message's sender comes from its content and the topic a
    node subscribed for, never from the resolved name."""
    return topic.lstrip("/")


def uav_name(i: int) -> str:
    """Node name of UAV i (0-based index -> 'uav_<i+1>')."""
    return f"uav_{i + 1}"


def uav_topic(i: int, kind: str) -> str:
    """Topic of UAV i (0-based) of one of UAV_KINDS."""
    if kind not in UAV_KINDS:
        raise KeyError(f"unknown UAV topic kind {kind!r}")
    return f"/{uav_name(i)}/{kind}"


def all_topics(n: int, lockstep: bool) -> dict[str, str]:
    """Every topic of a mission with n UAVs -> its type name (what the recorder records)."""
    topics = {uav_topic(i, k): t for i in range(n) for k, t in UAV_KINDS.items()}
    topics.update(LEADER_TOPICS)
    topics[MARKERS] = MARKER_ARRAY
    topics[DIAGNOSTICS] = DIAGNOSTIC_ARRAY
    if lockstep:
        topics[CLOCK] = CLOCK_TYPE
    return topics


TF = "/tf"  # written by the recorder into the bag (uav_sim.records.transforms_bag): no live publisher
TF_TYPE = "tf2_msgs/msg/TFMessage"


def bag_topics(n: int, lockstep: bool) -> dict[str, str]:
    """Every topic a mission's bag holds -> its type name: the recorded ones and /tf."""
    return {**all_topics(n, lockstep), TF: TF_TYPE}


def diagnostics_phase(node: str) -> int:
    """Step offset of a node's diagnostics: uav_<i> publishes them at steps i mod
    DIAGNOSTICS_EVERY, the leader at 0. Staggered, because the nodes of one process all
    building them in the same step stalled a realtime process (missed periods at N = 24)."""
    prefix = uav_name(0)[:-1]
    if node.startswith(prefix) and node[len(prefix):].isdigit():
        return int(node[len(prefix):]) % DIAGNOSTICS_EVERY
    return 0


def diagnostics_step(k: int, steps: int, phase: int = 0) -> bool:
    """Whether a mission node whose diagnostics_phase is `phase` publishes them at step k."""
    return k % DIAGNOSTICS_EVERY == phase or k == steps


def recorded_through(topic: str, count: int) -> int:
    """Last step k a topic's `count` messages cover (the formation view publishes every 10th;
    diagnostics come from many nodes and do not count towards progress)."""
    if topic == DIAGNOSTICS:
        return 1 << 62
    return MARKER_EVERY * count - 1 if topic == MARKERS else count - 1


def expected_messages(topic: str, steps: int, n_uavs: int | None = None) -> int:
    """Messages a complete mission of `steps` steps has on a topic (steps 0..steps).

    /diagnostics needs n_uavs: every UAV node and the virtual leader publish there.
    """
    if topic == MARKERS:
        return steps // MARKER_EVERY + 1
    if topic == TF:  # one transform a state message and a reference message
        if n_uavs is None:
            raise ValueError("expected_messages(/tf) needs n_uavs")
        return (n_uavs + 1) * (steps + 1)
    if topic == DIAGNOSTICS:
        if n_uavs is None:
            raise ValueError("expected_messages(/diagnostics) needs n_uavs")
        nodes = [LEADER_NODE] + [uav_name(i) for i in range(n_uavs)]
        return sum(_diagnostics_count(steps, diagnostics_phase(n)) for n in nodes)
    return steps + 1


def _diagnostics_count(steps: int, phase: int) -> int:
    on_schedule = (steps - phase) // DIAGNOSTICS_EVERY + 1 if steps >= phase else 0
    return on_schedule + (steps % DIAGNOSTICS_EVERY != phase)


def expected_sender(topic: str) -> str:
    """The node that owns a topic (what header.frame_id must say)."""
    parts = topic.strip("/").split("/")
    if parts[0] == "leader":
        return LEADER_NODE
    return parts[0]
