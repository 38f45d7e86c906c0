"""In-process engine: every UAV and the virtual leader stepped in one Python process.

Discrete semantics of DESIGN.md section 3: the step to k reads every neighbour's values
of step k-1. The per-step work is uav_sim.core.agents' UavGroup and LeaderAgent, which the
ROS nodes call too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from uav_consensus.frames import rotation
from uav_msgs_py.odometry_frames import as_heard
from uav_reference_ctrl.qp import STATUS_INACTIVE
from uav_sim.config.scenario import Scenario
from uav_sim.core.agents import LeaderAgent, LeaderFollowerWiring, UavGroup
from uav_sim.core.health import HEALTHY, Health, assess
from uav_sim.core.safety_filter import safety_filter
from uav_sim.core.vehicle import STATE_DIM
from uav_sim.core.wiring import safety_csr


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
    health: Health = HEALTHY  # uav_sim.core.health.assess of this record (run() fills it in)
    safety_active_steps: int = 0  # steps in which the safety filter corrected some UAV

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


def leader_follower_wiring(s: Scenario) -> LeaderFollowerWiring:
    """Leader UAV = the first UAV linked to the VL; every other UAV follows it."""
    lead = int(np.flatnonzero(s.graph.leader_links)[0])
    followers = np.array([i for i in range(s.n) if i != lead], dtype=np.int64)
    return LeaderFollowerWiring(lead, followers, s.formation[followers] - s.formation[lead], s.n)


def make_group(s: Scenario) -> UavGroup:
    """All UAVs of the scenario as one group over the whole-formation world."""
    lf = leader_follower_wiring(s) if s.law == "leader_follower" else None
    return UavGroup(np.arange(s.n), s.formation, s.reference.start, s.law, s.kappa, s.dt, s.substeps,
                    s.vehicle.packed(), s.graph.consensus_csr(), s.graph.uav_csr(), lf, s.rate_self_weight,
                    safety_filter(s, safety_csr(s)))


def run(s: Scenario, variant: str = "custom", start_positions: np.ndarray | None = None) -> Trajectory:
    """Simulate the scenario and return its trajectory record.

    start_positions (n, 3): the UAVs start hovering there instead of at their desired
    positions (the safety tests start UAVs in each other's places).
    """
    n, K, dt = s.n, s.steps, s.dt
    t = np.arange(K + 1) * dt
    group = make_group(s)
    if start_positions is not None:
        group.veh[:, :3] = start_positions
    leader = LeaderAgent(s.reference, s.ref_ctrl, s.vehicle.packed(), dt, K)
    leader_rows = np.flatnonzero(s.graph.leader_links).astype(np.int64)

    state = np.zeros((K + 1, n, STATE_DIM))
    rec = {name: np.zeros((K + 1, n, 6)) for name in ("xi", "dxi", "zeta")}
    r_d = np.zeros((K + 1, n, 3))
    xi_c, dxi_c = np.zeros((K + 1, 6)), np.zeros((K + 1, 6))
    ddxi_c, u_r, c_a = (np.zeros((K + 1, 6)) for _ in range(3))
    qp_status = np.full(K + 1, STATUS_INACTIVE, dtype=np.int64)
    thrust = np.zeros((K + 1, n))
    angle_cmd = np.zeros((K + 1, n, 3))

    # The world of step k-1: rows 0..n-1 UAVs, row n the virtual leader.
    w_xi, w_dxi, w_ddxi = np.zeros((n + 1, 6)), np.zeros((n + 1, 6)), np.zeros((n + 1, 6))
    w_zeta = np.zeros((n + 1, 6))
    w_veh = np.zeros((n + 1, STATE_DIM))

    def publish(k: int) -> None:
        state[k], r_d[k] = group.veh, group.r_d
        rec["xi"][k], rec["dxi"][k], rec["zeta"][k] = group.xi, group.dxi, group.zeta
        w_xi[:n], w_dxi[:n], w_ddxi[:n] = group.xi, group.dxi, group.ddxi
        w_zeta[:n] = group.zeta
        as_heard(group.veh, w_veh[:n])  # what a node decodes of /uav_i/state, bit for bit
        w_xi[n], w_dxi[n], w_ddxi[n] = leader.xi_c, leader.dxi_c, ddxi_c[k]
        xi_c[k], dxi_c[k] = leader.xi_c, leader.dxi_c

    publish(0)
    wall0 = time.perf_counter()
    for k in range(1, K + 1):
        out = leader.step(k, w_zeta, leader_rows)
        ddxi_c[k], u_r[k], c_a[k], qp_status[k] = out.ddxi_c, out.u_r, out.c_a, out.status
        group.step(w_xi, w_dxi, w_ddxi, w_zeta, w_veh)
        thrust[k], angle_cmd[k] = group.u[:, 0], group.cmd
        publish(k)
    wall = time.perf_counter() - wall0

    health = assess(s, state, r_d, rec["xi"], (xi_c, dxi_c, ddxi_c), qp_status)
    return Trajectory(s, variant, t, state, r_d, rec["xi"], rec["dxi"], rec["zeta"],
                      leader.xi_r, leader.dxi_r, leader.ddxi_r, xi_c, dxi_c, ddxi_c, u_r, c_a, qp_status,
                      thrust, angle_cmd, wall, health, 0 if group.safety is None else group.safety.active_steps)
