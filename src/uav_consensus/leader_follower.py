"""Leader-follower baseline: followers track one UAV's position plus a rotated offset.

No consensus: follower j's set-point is r_L + R(delta_L) (r_rel,j - r_rel,L) from the
leader UAV's last true position, velocity and frame estimate (step k-1).
"""

from __future__ import annotations

import numpy as np

from uav_consensus.frames import euler_rate_matrix, rotation


def follower_setpoints(leader_pos: np.ndarray, leader_vel: np.ndarray, leader_xi: np.ndarray,
                       leader_dxi: np.ndarray, offsets: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Set-points (position, velocity, acceleration; each (m, 3)) for offsets r_rel,j - r_rel,L.

    The leader's own acceleration is not measured, so the acceleration is only the
    centripetal part of the rotating offset.
    """
    rot = rotation(leader_xi[3:])
    omega = euler_rate_matrix(leader_xi[3:]) @ leader_dxi[3:]
    world = offsets @ rot.T
    w_off = np.cross(omega, world)
    return leader_pos + world, leader_vel + w_off, np.cross(omega, w_off)
