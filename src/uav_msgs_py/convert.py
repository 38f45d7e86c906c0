"""numpy -> rclpy message objects for every project topic (fills pre-allocated messages).

The one module of uav_msgs_py that imports the ROS message packages: only the ROS nodes
(and the tests that compare with rclpy) import it. The ROS-free parts live beside it and
are re-exported here so a node needs one import: the stamp and quaternion conventions in
uav_msgs_py.units, the readers of any binding's message objects in uav_msgs_py.fields.
header.frame_id carries the sender's name, but an Odometry's, which is "world" with the sender in
child_frame_id (DESIGN.md section 3).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from uav_msgs_py.fields import all_finite, correction_arrays, odometry_to_state, point_array, vector_arrays
from uav_msgs_py.odometry_frames import ODOMETRY_VALUES, encode_values
from uav_msgs_py.topics import CORRECTION_NAMES, WORLD_FRAME, XI_NAMES, ZETA_NAMES
from uav_msgs_py.units import NS, dt_ns, euler_to_quaternion, quaternion_to_euler, set_stamp, stamp_ns

__all__ = [  # the re-exported ROS-free helpers, then this module's own
    "NS", "all_finite", "correction_arrays", "dt_ns", "euler_to_quaternion", "odometry_to_state", "point_array",
    "quaternion_to_euler", "set_stamp", "stamp_ns", "vector_arrays",
    "clock_msg", "fill_correction", "fill_odometry", "fill_point", "fill_vector", "new_consensus", "new_correction",
    "new_maxdist", "new_odometry", "new_point", "new_vector",
]


# --- nav_msgs/Odometry: the true 12-state -------------------------------------------------

def new_odometry(sender: str) -> Odometry:
    """An Odometry to refill every step: the pose in "world", the twist in the sender's body frame."""
    msg = Odometry()
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = sender
    return msg


def fill_odometry(msg: Odometry, t_ns: int, state: np.ndarray) -> Odometry:
    """Write the 12-state (attitude as the ZYX quaternion, body twist) and the stamp into msg."""
    set_stamp(msg.header.stamp, t_ns)
    values = np.empty(ODOMETRY_VALUES)
    encode_values(np.asarray(state, dtype=np.float64), values)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = float(state[0]), float(state[1]), float(state[2])
    q.x, q.y, q.z, q.w = values[0:4].tolist()
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z = values[4:7].tolist()
    w.x, w.y, w.z = values[7:10].tolist()
    return msg


# --- sensor_msgs/JointState as a stamped, labelled vector ----------------------------------

def new_vector(sender: str, names: tuple[str, ...]) -> JointState:
    """A JointState labelled with names, to refill every step."""
    msg = JointState()
    msg.header.frame_id = sender
    msg.name = list(names)
    return msg


def fill_vector(msg: JointState, t_ns: int, value: np.ndarray, rate: np.ndarray | None = None,
                accel: np.ndarray | None = None) -> JointState:
    """position/velocity/effort = value/rate/acceleration (empty when not given)."""
    set_stamp(msg.header.stamp, t_ns)
    msg.position = np.asarray(value, dtype=np.float64)
    msg.velocity = np.asarray(rate, dtype=np.float64) if rate is not None else np.empty(0)
    msg.effort = np.asarray(accel, dtype=np.float64) if accel is not None else np.empty(0)
    return msg


def new_consensus(sender: str) -> JointState:
    """The /uav_<i>/consensus vector (xi_i and its derivatives)."""
    return new_vector(sender, XI_NAMES)


def new_maxdist(sender: str) -> JointState:
    """The /uav_<i>/maxdist vector (zeta_i)."""
    return new_vector(sender, ZETA_NAMES)


def new_correction(sender: str) -> JointState:
    """The /leader/correction vector (c_a, u_r, QP status)."""
    return new_vector(sender, CORRECTION_NAMES)


def fill_correction(msg: JointState, t_ns: int, c_a: np.ndarray, u_r: np.ndarray, status: int) -> JointState:
    """position = [c_a, status], velocity = [u_r, 0] (seven labelled entries)."""
    return fill_vector(msg, t_ns, np.append(c_a, float(status)), np.append(u_r, 0.0))


# --- geometry_msgs/PointStamped, rosgraph_msgs/Clock --------------------------------------

def new_point(sender: str) -> PointStamped:
    """A PointStamped to refill every step."""
    msg = PointStamped()
    msg.header.frame_id = sender
    return msg


def fill_point(msg: PointStamped, t_ns: int, p: np.ndarray) -> PointStamped:
    """Write the point and the stamp into msg."""
    set_stamp(msg.header.stamp, t_ns)
    msg.point.x, msg.point.y, msg.point.z = float(p[0]), float(p[1]), float(p[2])
    return msg


def clock_msg(t_ns: int) -> Clock:
    """A /clock message at t_ns."""
    msg = Clock()
    set_stamp(msg.clock, t_ns)
    return msg
