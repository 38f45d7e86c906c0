"""Acceleration limits of a quadrotor at a velocity (DESIGN.md section 4) and the margin kept.

Shared by the reference controller (its QP and governor) and the simulator (vehicle model,
scoring); pure numba. The packed parameter vector these kernels read is laid out here:
uav_sim.core.vehicle.VehicleParams.packed() fills it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Index layout of the packed parameter vector the kernels read.
P_MASS, P_G, P_KX, P_KY, P_KZ, P_QUAD = 0, 1, 2, 3, 4, 5
P_THMAX, P_PHMAX, P_FMAX = 6, 7, 8
P_K1Z, P_K2Z, P_K1A, P_K2A = 9, 10, 11, 12
P_K1X, P_K2X, P_K1Y, P_K2Y, P_VFF, P_AFF = 13, 14, 15, 16, 17, 18
N_PARAMS = 19


@njit(cache=True)
def drag(k: float, v: float, quadratic: bool) -> float:
    """Drag force on one axis: k v (linear) or k |v| v (quadratic)."""
    return k * abs(v) * v if quadratic else k * v


@njit(cache=True)
def accel_limits(v: np.ndarray, p: np.ndarray, a_pos: np.ndarray, a_neg: np.ndarray) -> None:
    """Acceleration limits at velocities v (m, 3) (paper eqs. 38-43, DESIGN.md section 4).

    The drag term shifts both bounds of an axis the same way (drag opposes motion whatever
    the thrust), so a_neg_x = -g tan(theta_max) - D_x/m; at rest a_neg = -a_pos horizontally.
    """
    m, g = p[P_MASS], p[P_G]
    quad = p[P_QUAD] > 0.5
    ax = g * np.tan(p[P_THMAX])
    ay = g * np.tan(p[P_PHMAX]) / np.cos(p[P_THMAX])
    for i in range(v.shape[0]):
        dx = drag(p[P_KX], v[i, 0], quad) / m
        dy = drag(p[P_KY], v[i, 1], quad) / m
        dz = drag(p[P_KZ], v[i, 2], quad) / m
        a_pos[i, 0] = ax - dx
        a_neg[i, 0] = -ax - dx
        a_pos[i, 1] = ay - dy
        a_neg[i, 1] = -ay - dy
        a_pos[i, 2] = p[P_FMAX] / m - dz - g
        a_neg[i, 2] = -dz - g



@njit(cache=True)
def shrink(lo: float, hi: float, fraction: float) -> tuple[float, float]:
    """Keep `fraction` of the authority in each direction free for the UAVs' own tracking.

    Both ends move towards c = clip(0, lo, hi) (zero acceleration, or the feasible value
    nearest to it): lo + f (c - lo), hi - f (hi - c). Relative to zero, so an asymmetric
    interval such as [-g, f_max/m - g] keeps its scarce upward authority in proportion.
    """
    c = min(max(0.0, lo), hi)
    return lo + fraction * (c - lo), hi - fraction * (hi - c)
