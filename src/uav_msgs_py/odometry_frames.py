"""The 12-state and nav_msgs/Odometry by the ROS convention, both ways, in compiled kernels.

nav_msgs/Odometry means the pose in header.frame_id and the twist in child_frame_id (REP 103,
REP 105): a UAV's state travels with header.frame_id "world", child_frame_id "uav_i", the
attitude as the Z-Y-X quaternion of R = Rz(psi) Ry(theta) Rx(phi), and the twist in the body
frame: linear v_b = R^T v, angular the body rates (p, q, r) of the Euler-angle rates. The
12-state [p, v, (phi, theta, psi), (phi', theta', psi')] keeps world velocity and Euler rates.

Why kernels: every decoder (the nodes' CDR reader, the bag readers of rclpy's or rosbags'
message objects) and the in-process engine, which hands its UAVs the states a neighbour would
decode (`as_heard`), must compute the same bits, so they all call these. The decode divides
by cos(theta): a message at theta = +-90 deg decodes to a non-finite state, which the
validation rejects, as no quadrotor flies there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

ODOMETRY_VALUES = 10  # qx, qy, qz, qw, body velocity (3), body rates (3)


@njit(cache=True)
def _quaternion(phi: float, theta: float, psi: float, out: np.ndarray) -> None:
    """(x, y, z, w) of R = Rz(psi) Ry(theta) Rx(phi) into out[0:4]."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    out[0] = sr * cp * cy - cr * sp * sy
    out[1] = cr * sp * cy + sr * cp * sy
    out[2] = cr * cp * sy - sr * sp * cy
    out[3] = cr * cp * cy + sr * sp * sy


@njit(cache=True)
def _rotation(x: float, y: float, z: float, w: float) -> np.ndarray:
    """R (body -> world) of a unit quaternion (x, y, z, w)."""
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return R


@njit(cache=True)
def encode_values(state: np.ndarray, out: np.ndarray) -> None:
    """out (10,): the quaternion, the body-frame velocity and the body rates of a 12-state."""
    phi, theta, psi = state[6], state[7], state[8]
    _quaternion(phi, theta, psi, out)
    R = _rotation(out[0], out[1], out[2], out[3])
    for a in range(3):  # v_b = R^T v
        out[4 + a] = R[0, a] * state[3] + R[1, a] * state[4] + R[2, a] * state[5]
    dphi, dtheta, dpsi = state[9], state[10], state[11]
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    out[7] = dphi - dpsi * st
    out[8] = dtheta * cf + dpsi * sf * ct
    out[9] = -dtheta * sf + dpsi * cf * ct


@njit(cache=True)
def decode_values(pose: np.ndarray, twist: np.ndarray, out: np.ndarray) -> None:
    """out (12,): the 12-state of an Odometry's pose (x, y, z, qx, qy, qz, qw) and body twist (6)."""
    x, y, z, w = pose[3], pose[4], pose[5], pose[6]
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    R = _rotation(x, y, z, w)
    for a in range(3):
        out[a] = pose[a]
        out[3 + a] = R[a, 0] * twist[0] + R[a, 1] * twist[1] + R[a, 2] * twist[2]  # v = R v_b
    out[6], out[7], out[8] = phi, theta, psi
    p, q, r = twist[3], twist[4], twist[5]
    sf, cf, ct = math.sin(phi), math.cos(phi), math.cos(theta)
    turn = q * sf + r * cf
    out[9] = p + turn * math.sin(theta) / ct
    out[10] = q * cf - r * sf
    out[11] = turn / ct


@njit(cache=True)
def as_heard(states: np.ndarray, out: np.ndarray) -> None:
    """out (n, 12): each state as a node decodes it from its Odometry (what the engine hands
    the safety filter and the leader-follower law, so that a lockstep graph equals it)."""
    values = np.empty(ODOMETRY_VALUES)
    pose = np.empty(7)
    for i in range(states.shape[0]):
        encode_values(states[i], values)
        pose[0:3] = states[i, 0:3]
        pose[3:7] = values[0:4]
        decode_values(pose, values[4:10], out[i])


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel now, with the signatures the codecs
    and the engine call them with: a node does while it starts, not in a timed step."""
    s = np.zeros((1, 12))
    as_heard(s, s.copy())
    values = np.zeros(ODOMETRY_VALUES)
    encode_values(s[0], values)
    decode_values(np.zeros(7), values[4:], s[0])  # a slice, as OdometryWriter's values hand it
    decode_values(np.zeros(7), np.zeros(6), s[0])  # whole arrays, as the CDR reader's
