"""Quadrotor model, acceleration limits and cascaded PD controller (DESIGN.md section 4).

Everything here is pure numpy/numba and ROS-free. The hot kernels work on a batch
of UAVs (arrays with a leading UAV axis) so that the in-process engine steps all
UAVs in one call and a ROS node steps its one UAV with the *same* kernel.

State layout per UAV (12,): x y z, vx vy vz, phi theta psi, dphi dtheta dpsi.
Input layout per UAV (4,): u1 (total thrust, N), u2 u3 u4 (angular accelerations).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# The packed parameter vector's layout and the acceleration limits live with the reference
# controller, which needs them too and must not import the simulator.
from uav_reference_ctrl.limits import (  # noqa: F401  (re-exported: the vehicle's layout)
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
    P_KY,
    P_KZ,
    P_MASS,
    P_PHMAX,
    P_QUAD,
    P_THMAX,
    P_VFF,
    accel_limits,
)
from uav_reference_ctrl.limits import drag as _drag
from uav_sim.config.vehicle_params import VehicleParams, limits_at  # noqa: F401  (re-exported)

STATE_DIM = 12
INPUT_DIM = 4


@njit(cache=True)
def _derivative(s: np.ndarray, u: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:
    """Time derivative of one UAV's state under constant input u (DESIGN.md eq. of section 4)."""
    m = p[P_MASS]
    quad = p[P_QUAD] > 0.5
    sphi, cphi = np.sin(s[6]), np.cos(s[6])
    sth, cth = np.sin(s[7]), np.cos(s[7])
    sps, cps = np.sin(s[8]), np.cos(s[8])
    u1 = u[0]
    out[0] = s[3]
    out[1] = s[4]
    out[2] = s[5]
    out[3] = (u1 * (sphi * sps + cphi * cps * sth) - _drag(p[P_KX], s[3], quad)) / m
    out[4] = (u1 * (cphi * sth * sps - cps * sphi) - _drag(p[P_KY], s[4], quad)) / m
    out[5] = (u1 * cth * cphi - _drag(p[P_KZ], s[5], quad)) / m - p[P_G]
    out[6] = s[9]
    out[7] = s[10]
    out[8] = s[11]
    out[9] = u[1]
    out[10] = u[2]
    out[11] = u[3]


@njit(cache=True)
def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def _pd_terms(s: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
              p: np.ndarray) -> tuple[float, float, float]:
    """The PD's unsaturated pitch and roll set-points and its thrust numerator (times tilt)."""
    ex, ey, ez = r_d[0] - s[0], r_d[1] - s[1], r_d[2] - s[2]
    if p[P_VFF] > 0.5:
        evx, evy, evz = v_d[0] - s[3], v_d[1] - s[4], v_d[2] - s[5]
    else:
        evx, evy, evz = -s[3], -s[4], -s[5]
    fx = fy = fz = 0.0
    if p[P_AFF] > 0.5:
        m, quad = p[P_MASS], p[P_QUAD] > 0.5
        fx = a_d[0] + _drag(p[P_KX], v_d[0], quad) / m
        fy = a_d[1] + _drag(p[P_KY], v_d[1], quad) / m
        fz = a_d[2] + _drag(p[P_KZ], v_d[2], quad) / m
    g = p[P_G]
    thrust = p[P_K1Z] * ez + p[P_K2Z] * evz + p[P_MASS] * (g + fz)
    theta = p[P_K1X] * ex + p[P_K2X] * evx + fx / g
    phi = -(p[P_K1Y] * ey + p[P_K2Y] * evy + fy / g)
    return theta, phi, thrust


@njit(cache=True)
def nominal_accel(s: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
                  p: np.ndarray, out: np.ndarray) -> None:
    """The acceleration the PD commands (saturated): g theta_d, -g phi_d, u1 cos/m - g.

    What the safety filter corrects; the same formulas as control_inputs.
    """
    theta, phi, thrust = _pd_terms(s, r_d, v_d, a_d, p)
    g = p[P_G]
    tilt = np.cos(s[7]) * np.cos(s[6])
    out[0] = g * _clip(theta, -p[P_THMAX], p[P_THMAX])
    out[1] = -g * _clip(phi, -p[P_PHMAX], p[P_PHMAX])
    out[2] = _clip(thrust / tilt, 0.0, p[P_FMAX]) * tilt / p[P_MASS] - g


@njit(cache=True)
def control_corrected(s: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray, p: np.ndarray,
                      da: np.ndarray, u: np.ndarray, angle_cmd: np.ndarray) -> None:
    """control_inputs plus an acceleration correction da (the safety filter's).

    da is added to the saturated command (tilt da/g horizontally, thrust m da / tilt
    vertically), then saturated again. With da = 0 every bit equals control_inputs.
    """
    theta, phi, thrust = _pd_terms(s, r_d, v_d, a_d, p)
    g = p[P_G]
    tilt = np.cos(s[7]) * np.cos(s[6])
    u1 = thrust / tilt
    theta_d = _clip(theta, -p[P_THMAX], p[P_THMAX])
    phi_d = _clip(phi, -p[P_PHMAX], p[P_PHMAX])
    if da[0] != 0.0 or da[1] != 0.0 or da[2] != 0.0:
        u1 = _clip(u1, 0.0, p[P_FMAX]) + p[P_MASS] * da[2] / tilt
        theta_d = _clip(theta_d + da[0] / g, -p[P_THMAX], p[P_THMAX])
        phi_d = _clip(phi_d - da[1] / g, -p[P_PHMAX], p[P_PHMAX])
    u[0] = _clip(u1, 0.0, p[P_FMAX])
    angle_cmd[0], angle_cmd[1], angle_cmd[2] = phi_d, theta_d, 0.0
    k1a, k2a = p[P_K1A], p[P_K2A]
    u[1] = k1a * (phi_d - s[6]) - k2a * s[9]
    u[2] = k1a * (theta_d - s[7]) - k2a * s[10]
    u[3] = k1a * (0.0 - s[8]) - k2a * s[11]


_NO_CORRECTION = np.zeros(3)


@njit(cache=True)
def control_inputs(s: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
                   p: np.ndarray, u: np.ndarray, angle_cmd: np.ndarray) -> None:
    """Cascaded PD of one UAV: thrust by feedback linearisation, saturated tilt set-points.

    Writes u = [u1, u2, u3, u4] and the saturated set-points angle_cmd = [phi_d, theta_d, psi_d].
    With velocity feed-forward on, the damping acts on the velocity error v_d - v instead of
    on -v; with acceleration feed-forward on, the set-point's acceleration a_d plus the drag
    at v_d is added (as tilt a/g horizontally, as thrust m a vertically). Both remove the
    lag of a moving set-point; DESIGN.md's literal form is the case with both off.
    """
    control_corrected(s, r_d, v_d, a_d, p, _NO_CORRECTION, u, angle_cmd)


@njit(cache=True)
def rk4_step(s: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float, substeps: int) -> None:
    """Advance one UAV's state in place by dt with input u held constant, RK4 with substeps."""
    h = dt / substeps
    k1 = np.empty(STATE_DIM)
    k2 = np.empty(STATE_DIM)
    k3 = np.empty(STATE_DIM)
    k4 = np.empty(STATE_DIM)
    tmp = np.empty(STATE_DIM)
    for _ in range(substeps):
        _derivative(s, u, p, k1)
        for j in range(STATE_DIM):
            tmp[j] = s[j] + 0.5 * h * k1[j]
        _derivative(tmp, u, p, k2)
        for j in range(STATE_DIM):
            tmp[j] = s[j] + 0.5 * h * k2[j]
        _derivative(tmp, u, p, k3)
        for j in range(STATE_DIM):
            tmp[j] = s[j] + h * k3[j]
        _derivative(tmp, u, p, k4)
        for j in range(STATE_DIM):
            s[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


_NO_CORRECTIONS = np.zeros((1, 3))


@njit(cache=True)
def step_vehicles_corrected(states: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
                            p: np.ndarray, dt: float, substeps: int, u_out: np.ndarray,
                            cmd_out: np.ndarray, da: np.ndarray) -> None:
    """step_vehicles with the safety filter's acceleration corrections da (n, 3), or (1, 3) zeros."""
    one = da.shape[0] == 1
    for i in range(states.shape[0]):
        control_corrected(states[i], r_d[i], v_d[i], a_d[i], p, da[0] if one else da[i], u_out[i], cmd_out[i])
        rk4_step(states[i], u_out[i], p, dt, substeps)


@njit(cache=True)
def step_vehicles(states: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray,
                  p: np.ndarray, dt: float, substeps: int, u_out: np.ndarray,
                  cmd_out: np.ndarray) -> None:
    """One control period for a batch of UAVs: control from the current state, then RK4.

    states (n, 12) is advanced in place; u_out (n, 4) and cmd_out (n, 3) receive the
    inputs and saturated angle set-points that were held over the period.
    """
    step_vehicles_corrected(states, r_d, v_d, a_d, p, dt, substeps, u_out, cmd_out, _NO_CORRECTIONS)


def hover_state(position: np.ndarray) -> np.ndarray:
    """State of a UAV at rest, level, at the given position."""
    s = np.zeros(STATE_DIM)
    s[:3] = position
    return s
