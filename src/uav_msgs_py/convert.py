"""numpy <-> message conversion for every project topic (fills pre-allocated messages).

Stamps are integer nanoseconds k * dt_ns, so the step index of a message is exact.
header.frame_id carries the sender's name (DESIGN.md section 3).
nav_msgs/Odometry carries the world-frame velocity in twist.linear and the Euler-angle
rates [phi', theta', psi'] in twist.angular; the attitude is the ZYX quaternion.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from uav_msgs_py.topics import CORRECTION_NAMES, XI_NAMES, ZETA_NAMES

NS = 1_000_000_000


def dt_ns(dt: float) -> int:
    """Period in integer nanoseconds (a dt that is not a whole number of ns is rounded)."""
    return int(round(dt * NS))


def set_stamp(stamp: Any, t_ns: int) -> None:  # builtin_interfaces/Time, any binding
    stamp.sec, stamp.nanosec = divmod(int(t_ns), NS)


def stamp_ns(stamp: Any) -> int:
    return stamp.sec * NS + stamp.nanosec


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(psi) Ry(theta) Rx(phi)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def quaternion_to_euler(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Inverse of euler_to_quaternion (phi, theta, psi)."""
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


# --- nav_msgs/Odometry: the true 12-state -------------------------------------------------

def new_odometry(sender: str) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = sender
    msg.child_frame_id = sender
    return msg


def fill_odometry(msg: Odometry, t_ns: int, state: np.ndarray) -> Odometry:
    set_stamp(msg.header.stamp, t_ns)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = float(state[0]), float(state[1]), float(state[2])
    q.x, q.y, q.z, q.w = euler_to_quaternion(float(state[6]), float(state[7]), float(state[8]))
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z = float(state[3]), float(state[4]), float(state[5])
    w.x, w.y, w.z = float(state[9]), float(state[10]), float(state[11])
    return msg


def odometry_to_state(msg: Odometry) -> np.ndarray:
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    phi, theta, psi = quaternion_to_euler(q.x, q.y, q.z, q.w)
    return np.array([p.x, p.y, p.z, v.x, v.y, v.z, phi, theta, psi, w.x, w.y, w.z])


# --- sensor_msgs/JointState as a stamped, labelled vector ----------------------------------

def new_vector(sender: str, names: tuple[str, ...]) -> JointState:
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


def vector_arrays(msg: JointState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.array(msg.position, dtype=float), np.array(msg.velocity, dtype=float),
            np.array(msg.effort, dtype=float))


def new_consensus(sender: str) -> JointState:
    return new_vector(sender, XI_NAMES)


def new_maxdist(sender: str) -> JointState:
    return new_vector(sender, ZETA_NAMES)


def new_correction(sender: str) -> JointState:
    return new_vector(sender, CORRECTION_NAMES)


def fill_correction(msg: JointState, t_ns: int, c_a: np.ndarray, u_r: np.ndarray, status: int) -> JointState:
    """position = [c_a, status], velocity = [u_r, 0] (seven labelled entries)."""
    return fill_vector(msg, t_ns, np.append(c_a, float(status)), np.append(u_r, 0.0))


def correction_arrays(msg: JointState) -> tuple[np.ndarray, np.ndarray, int]:
    pos, vel, _ = vector_arrays(msg)
    return pos[:6], vel[:6], int(round(pos[6]))


# --- geometry_msgs/PointStamped, rosgraph_msgs/Clock --------------------------------------

def new_point(sender: str) -> PointStamped:
    msg = PointStamped()
    msg.header.frame_id = sender
    return msg


def fill_point(msg: PointStamped, t_ns: int, p: np.ndarray) -> PointStamped:
    set_stamp(msg.header.stamp, t_ns)
    msg.point.x, msg.point.y, msg.point.z = float(p[0]), float(p[1]), float(p[2])
    return msg


def point_array(msg: PointStamped) -> np.ndarray:
    return np.array([msg.point.x, msg.point.y, msg.point.z])


def clock_msg(t_ns: int) -> Clock:
    msg = Clock()
    set_stamp(msg.clock, t_ns)
    return msg


def all_finite(*arrays: np.ndarray) -> bool:
    """True when every value is finite (messages with NaN or inf are rejected and counted)."""
    return all(bool(np.isfinite(a).all()) for a in arrays)
