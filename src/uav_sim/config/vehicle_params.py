"""A quadrotor type as a scenario configures it: its constants, gains and acceleration limits.

The model that flies it is uav_sim.core.vehicle; the parameters live with the configuration so
that scenarios, presets and generators need nothing from the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_reference_ctrl.limits import (
    N_PARAMS,
    P_AFF,
    P_FMAX,
    P_G,
    P_K1A,
    P_K1X,
    P_K1Y,
    P_K1Z,
    P_K2A,
    P_K2X,
    P_K2Y,
    P_K2Z,
    P_KX,
    P_KZ,
    P_MASS,
    P_PHMAX,
    P_QUAD,
    P_THMAX,
    P_VFF,
    accel_limits,
)


@dataclass(frozen=True)
class VehicleParams:
    """Physical constants and local-controller gains of one quadrotor type."""

    mass: float
    gravity: float
    drag_model: str  # "linear" (D = k v) or "quadratic" (D = k |v| v)
    drag: tuple[float, float, float]
    tilt_max: tuple[float, float]  # (theta_max pitch, phi_max roll), rad
    f_max: float  # total thrust limit, N
    k1z: float = 100.0
    k2z: float = 20.0
    k1_angle: float = 100.0
    k2_angle: float = 15.0
    k1_pos: tuple[float, float] = (1.2, 1.2)
    k2_pos: tuple[float, float] = (1.0, 1.0)
    velocity_feedforward: bool = True
    accel_feedforward: bool = True
    name: str = field(default="custom", compare=False)

    def packed(self) -> np.ndarray:
        """Parameter vector in the layout the numba kernels read."""
        p = np.zeros(N_PARAMS)
        p[P_MASS], p[P_G] = self.mass, self.gravity
        p[P_KX:P_KZ + 1] = self.drag
        p[P_QUAD] = 1.0 if self.drag_model == "quadratic" else 0.0
        p[P_THMAX], p[P_PHMAX] = self.tilt_max
        p[P_FMAX] = self.f_max
        p[P_K1Z], p[P_K2Z] = self.k1z, self.k2z
        p[P_K1A], p[P_K2A] = self.k1_angle, self.k2_angle
        p[P_K1X], p[P_K1Y] = self.k1_pos
        p[P_K2X], p[P_K2Y] = self.k2_pos
        p[P_VFF] = 1.0 if self.velocity_feedforward else 0.0
        p[P_AFF] = 1.0 if self.accel_feedforward else 0.0
        return p

    def hover_thrust(self) -> float:
        return self.mass * self.gravity



def limits_at(v: np.ndarray, params: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Convenience wrapper: (a_pos, a_neg) for velocities of shape (m, 3) or (3,)."""
    v2 = np.atleast_2d(np.asarray(v, dtype=float))
    a_pos = np.empty_like(v2)
    a_neg = np.empty_like(v2)
    accel_limits(v2, params.packed(), a_pos, a_neg)
    if np.ndim(v) == 1:
        return a_pos[0], a_neg[0]
    return a_pos, a_neg
