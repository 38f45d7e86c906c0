"""Conventions every message binding shares: integer-nanosecond stamps and the ZYX quaternion.

Pure Python (no ROS import), so the CDR codecs, the bag readers and the analysis use the
same definitions as the rclpy nodes. Stamps are integer nanoseconds k * dt_ns, so the step
index of a message is exact; the attitude (phi, theta, psi) travels as the quaternion of
R = Rz(psi) Ry(theta) Rx(phi).
"""

from __future__ import annotations

import math
from typing import Any

NS = 1_000_000_000


def dt_ns(dt: float) -> int:
    """Period in integer nanoseconds (a dt that is not a whole number of ns is rounded)."""
    return int(round(dt * NS))


def set_stamp(stamp: Any, t_ns: int) -> None:
    """Write t_ns into a builtin_interfaces/Time of any binding (rclpy or rosbags)."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), NS)


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time of any binding as integer nanoseconds."""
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
