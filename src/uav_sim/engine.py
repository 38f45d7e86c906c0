"""In-process engine: every UAV and the virtual leader stepped in one Python process.

Discrete semantics of DESIGN.md section 3: the step to k reads every neighbour's values
of step k-1. The per-agent work is done by the same kernels the ROS nodes call
(uav_consensus.consensus / maxdist / frames, uav_reference_ctrl.leader, uav_sim.vehicle).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from uav_consensus.consensus import pinned_step, ren_step
from uav_consensus.frames import desired_states, rotation
from uav_consensus.leader_follower import follower_setpoints
from uav_consensus.maxdist import combine, initial_zeta, maxdist_step
from uav_reference_ctrl.leader import VirtualLeader
from uav_reference_ctrl.qp import STATUS_INACTIVE
from uav_sim.scenario import Scenario
from uav_sim.vehicle import STATE_DIM, hover_state, step_vehicles


@dataclass
class Trajectory:
    """Everything a run produced, per step k = 0..K (index k is time k dt).

    Quantities "applied over (k-1, k]" (ddxi_c, u_r, c_a, qp_status, thrust, angle_cmd)
    are zero at k = 0.
    """

    scenario: Scenario
    variant: str
    t: np.ndarray  # (K+1,)
    state: np.ndarray  # (K+1, n, 12) true UAV states
    r_d: np.ndarray  # (K+1, n, 3) desired positions
    xi: np.ndarray  # (K+1, n, 6) each UAV's frame estimate
    dxi: np.ndarray  # (K+1, n, 6)
    zeta: np.ndarray  # (K+1, n, 6) max-distance states
    xi_r: np.ndarray  # (K+1, 6) uncorrected reference and its rates
    dxi_r: np.ndarray
    ddxi_r: np.ndarray
    xi_c: np.ndarray  # (K+1, 6) controlled reference (the VL's output)
    dxi_c: np.ndarray
    ddxi_c: np.ndarray  # applied over (k-1, k]
    u_r: np.ndarray
    c_a: np.ndarray
    qp_status: np.ndarray  # (K+1,) int, uav_reference_ctrl.qp.STATUS_*
    thrust: np.ndarray  # (K+1, n)
    angle_cmd: np.ndarray  # (K+1, n, 3) saturated [phi_d, theta_d, psi_d]
    wall_s: float = 0.0

    @property
    def pos(self) -> np.ndarray:
        return self.state[:, :, 0:3]

    @property
    def vel(self) -> np.ndarray:
        return self.state[:, :, 3:6]

    @property
    def att(self) -> np.ndarray:
        return self.state[:, :, 6:9]


def initial_positions(s: Scenario) -> np.ndarray:
    """UAVs start hovering at their desired positions of xi_r(0)."""
    start = s.reference.start
    return start[:3] + s.formation @ rotation(start[3:]).T


def run(s: Scenario, variant: str = "custom") -> Trajectory:
    """Simulate the scenario and return its trajectory record."""
    n, K, dt = s.n, s.steps, s.dt
    t = np.arange(K + 1) * dt
    xi_r, dxi_r, ddxi_r = s.reference.sample(t)
    p = s.vehicle.packed()
    r_rel = np.ascontiguousarray(s.formation)

    state = np.zeros((K + 1, n, STATE_DIM))
    rec = {name: np.zeros((K + 1, n, 6)) for name in ("xi", "dxi", "zeta")}
    r_d = np.zeros((K + 1, n, 3))
    xi_c, dxi_c = np.zeros((K + 1, 6)), np.zeros((K + 1, 6))
    ddxi_c, u_r, c_a = (np.zeros((K + 1, 6)) for _ in range(3))
    qp_status = np.full(K + 1, STATUS_INACTIVE, dtype=np.int64)
    thrust = np.zeros((K + 1, n))
    angle_cmd = np.zeros((K + 1, n, 3))

    # Agent "world": rows 0..n-1 UAVs, row n the virtual leader.
    w_xi = np.zeros((n + 1, 6))
    w_dxi = np.zeros((n + 1, 6))
    w_xi[:] = s.reference.start
    new_xi, new_dxi = np.zeros((n, 6)), np.zeros((n, 6))
    zeta_prev = initial_zeta(r_rel)
    zeta_new = np.empty_like(zeta_prev)
    rows = np.arange(n, dtype=np.int64)
    ccsr, ucsr = s.graph.consensus_csr(), s.graph.uav_csr()
    leader_ids = np.flatnonzero(s.graph.leader_links)

    veh = np.array([hover_state(x) for x in initial_positions(s)])
    v_d = np.zeros((n, 3))
    a_d = np.zeros((n, 3))
    ddxi = np.zeros((n, 6))
    rd_now = np.zeros((n, 3))
    u = np.zeros((n, 4))
    cmd = np.zeros((n, 3))
    vl = VirtualLeader(s.ref_ctrl, p, xi_r[0], dxi_r[0]) if s.ref_ctrl.enabled else None
    lf_leader = int(leader_ids[0])
    lf_followers = np.array([i for i in range(n) if i != lf_leader], dtype=np.int64)
    lf_offsets = r_rel[lf_followers] - r_rel[lf_leader]

    state[0] = veh
    rec["xi"][0] = w_xi[:n]
    rec["zeta"][0] = zeta_prev
    r_d[0] = initial_positions(s)
    xi_c[0], dxi_c[0] = xi_r[0], dxi_r[0]

    wall0 = time.perf_counter()
    for k in range(1, K + 1):
        # Virtual leader: controlled reference for step k from its own state at k-1.
        if vl is not None:
            out = vl.step(dt, xi_r[k - 1], dxi_r[k - 1], ddxi_r[k - 1], combine(zeta_prev, leader_ids))
            xi_c[k], dxi_c[k] = vl.xi, vl.dxi
            ddxi_c[k], u_r[k], c_a[k], qp_status[k] = out.ddxi_c, out.u_r, out.c_a, out.status
        else:
            xi_c[k], dxi_c[k] = xi_r[k], dxi_r[k]
            ddxi_c[k] = u_r[k] = ddxi_r[k - 1]

        # UAVs: frame estimates from neighbours' values of step k-1.
        if s.law == "ren":
            ren_step(w_xi, w_dxi, rows, ccsr.ptr, ccsr.idx, ccsr.w, s.kappa, dt, new_xi, new_dxi)
        elif s.law == "first_order":
            pinned_step(w_xi, rows, ccsr.ptr, ccsr.idx, ccsr.w, s.kappa, dt, new_xi, new_dxi)
        if s.law == "leader_follower":
            new_xi[:] = w_xi[n] + dt * w_dxi[n]
            new_dxi[:] = w_dxi[n]
        # the estimate's acceleration, exact for the explicit Euler step of the laws
        np.subtract(new_dxi, w_dxi[:n], out=ddxi)
        ddxi /= dt
        desired_states(new_xi, new_dxi, ddxi, r_rel, rd_now, v_d, a_d)
        if s.law == "leader_follower":
            rd_now[lf_followers], v_d[lf_followers], a_d[lf_followers] = follower_setpoints(
                veh[lf_leader, :3], veh[lf_leader, 3:6], w_xi[lf_leader], w_dxi[lf_leader], lf_offsets)
        maxdist_step(zeta_prev, rows, ucsr.ptr, ucsr.idx, zeta_new)

        step_vehicles(veh, rd_now, v_d, a_d, p, dt, s.substeps, u, cmd)

        state[k] = veh
        r_d[k] = rd_now
        rec["xi"][k], rec["dxi"][k], rec["zeta"][k] = new_xi, new_dxi, zeta_new
        thrust[k] = u[:, 0]
        angle_cmd[k] = cmd
        w_xi[:n], w_dxi[:n] = new_xi, new_dxi
        w_xi[n], w_dxi[n] = xi_c[k], dxi_c[k]
        zeta_prev, zeta_new = zeta_new, zeta_prev
    wall = time.perf_counter() - wall0

    return Trajectory(s, variant, t, state, r_d, rec["xi"], rec["dxi"], rec["zeta"],
                      xi_r, dxi_r, ddxi_r, xi_c, dxi_c, ddxi_c, u_r, c_a, qp_status,
                      thrust, angle_cmd, wall)
