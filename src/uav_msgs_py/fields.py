"""Values read out of message objects of any binding: rclpy's, or the ones rosbags deserializes.

Only attribute access, no ROS import, so the bag readers and the analysis need no ROS
install. Mapping (DESIGN.md section 3): nav_msgs/Odometry carries the pose in "world" (the
attitude as the ZYX quaternion) and the twist in the UAV's body frame child_frame_id:
body-frame velocity in twist.linear, body rates (p, q, r) in twist.angular; a
sensor_msgs/JointState vector is value/rate/acceleration in position/velocity/effort;
/leader/correction is position = [c_a, status], velocity = [u_r, 0].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uav_msgs_py.odometry_frames import decode_values
from uav_msgs_py.units import quaternion_to_euler


def odometry_to_state(msg: Any, world_twist: bool = False) -> np.ndarray:
    """The 12-state [p, v, (phi, theta, psi), Euler-angle rates] of a nav_msgs/Odometry, its
    twist in the body frame (uav_msgs_py.odometry_frames), or with world_twist, as bags
    recorded before that convention have it: world velocity and Euler rates."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    if world_twist:
        phi, theta, psi = quaternion_to_euler(q.x, q.y, q.z, q.w)
        return np.array([p.x, p.y, p.z, v.x, v.y, v.z, phi, theta, psi, w.x, w.y, w.z])
    state = np.empty(12)
    decode_values(np.array([p.x, p.y, p.z, q.x, q.y, q.z, q.w]), np.array([v.x, v.y, v.z, w.x, w.y, w.z]), state)
    return state


def vector_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(value, rate, acceleration) of a sensor_msgs/JointState vector (empty where not sent)."""
    return (np.array(msg.position, dtype=float), np.array(msg.velocity, dtype=float),
            np.array(msg.effort, dtype=float))


def correction_arrays(msg: Any) -> tuple[np.ndarray, np.ndarray, int]:
    """(c_a, u_r, QP status) of a /leader/correction JointState."""
    pos, vel, _ = vector_arrays(msg)
    return pos[:6], vel[:6], int(round(pos[6]))


def point_array(msg: Any) -> np.ndarray:
    """The point of a geometry_msgs/PointStamped."""
    return np.array([msg.point.x, msg.point.y, msg.point.z])


def all_finite(*arrays: np.ndarray) -> bool:
    """True when every value is finite (messages with NaN or inf are rejected and counted)."""
    return all(bool(np.isfinite(a).all()) for a in arrays)
