"""The per-step work of UAVs and of the virtual leader, shared by the engine and the ROS nodes.

Both take their neighbours' values of step k-1 from a "world": arrays whose rows are
agents. The in-process engine passes the whole formation (rows 0..n-1 UAVs, row n the
virtual leader); a ROS node passes a small world of itself, the neighbours it heard and
the leader. Neighbour lists name world rows, in the engine's order (ascending UAV ids,
the leader last), so both paths do the same arithmetic in the same order and give the
same numbers to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_consensus.consensus import pinned_step, ren_step, ren_step_own_weighted
from uav_consensus.frames import desired_states, rotation
from uav_consensus.graph import Csr
from uav_consensus.leader_follower import follower_setpoints
from uav_consensus.maxdist import combine, maxdist_step
from uav_reference_ctrl.leader import ReferenceCtrlSettings
from uav_reference_ctrl.qp import STATUS_INACTIVE
from uav_reference_ctrl.trajectory import ReferenceTrajectory
from uav_sim.core.safety_filter import SafetyFilter
from uav_sim.core.vehicle import hover_state, step_vehicles, step_vehicles_corrected

HOLD_HORIZON_S = 1.0  # an isolated UAV extrapolates its frame estimate this long, then holds it
RESTORE_RAMP_TAUS = 1.0  # a neighbour back after a drop fades in over this many time constants 1/kappa


@dataclass(frozen=True)
class LeaderFollowerWiring:
    """For law leader_follower: which world row is the leader UAV, and who follows it."""

    leader_row: int  # world row of the leader UAV
    followers: np.ndarray  # indices (into the group) of the followers
    offsets: np.ndarray  # (m, 3) r_rel,j - r_rel,leader
    vl_row: int  # world row of the virtual leader


class UavGroup:
    """State and step of a group of UAVs (the whole formation, or one ROS node's UAV)."""

    def __init__(self, rows: np.ndarray, r_rel: np.ndarray, start: np.ndarray, law: str, kappa: float,
                 dt: float, substeps: int, vehicle_packed: np.ndarray, consensus_csr: Csr, maxdist_csr: Csr,
                 leader_follower: LeaderFollowerWiring | None = None, rate_self_weight: float = 0.0,
                 safety: SafetyFilter | None = None):
        self.safety = safety  # None: no safety filter (safety.enabled false)
        self.rows = np.asarray(rows, dtype=np.int64)
        self.r_rel = np.ascontiguousarray(r_rel, dtype=float)
        m = self.rows.size
        self.law, self.kappa, self.dt, self.substeps = law, kappa, dt, substeps
        self.rate_self_weight = float(rate_self_weight)  # 0: the paper's law (ren_step)
        self.p = vehicle_packed
        self.ccsr, self.ucsr, self.lf = consensus_csr, maxdist_csr, leader_follower
        # step-0 values: hovering at the desired positions of xi_r(0), estimates = xi_r(0)
        self.xi = np.tile(np.asarray(start, dtype=float), (m, 1))
        self.dxi = np.zeros((m, 6))
        self.zeta = np.hstack([self.r_rel, self.r_rel])
        self.r_d = start[:3] + self.r_rel @ rotation(start[3:]).T
        self.veh = np.array([hover_state(x) for x in self.r_d])
        self.v_d = np.zeros((m, 3))
        self.a_d = np.zeros((m, 3))
        self.ddxi = np.zeros((m, 6))
        self.u = np.zeros((m, 4))
        self.cmd = np.zeros((m, 3))
        self.weights = self.ccsr.w.copy()  # consensus weights in use: 0 for a dropped neighbour
        self.own_weights = self._own_weights(self.weights)  # each row's own-rate weight (ren)
        self.isolated_steps = np.zeros(m, dtype=np.int64)
        # a restored neighbour's fade-in: steps into it, per CSR entry (0: none), out of ramp_steps
        self._ramp = np.zeros(self.ccsr.w.size, dtype=np.int64)
        self._held = np.zeros((m, 6))  # an isolated row's rate when a neighbour came back: its side of the fade
        self.ramp_steps = max(1, int(round(RESTORE_RAMP_TAUS / (kappa * dt))))
        self._xi_new = np.empty((m, 6))
        self._dxi_new = np.empty((m, 6))
        self._zeta_new = np.empty((m, 6))

    def step(self, w_xi: np.ndarray, w_dxi: np.ndarray, w_ddxi: np.ndarray, w_zeta: np.ndarray,
             w_veh: np.ndarray | None, w_age: np.ndarray | None = None) -> None:
        """Advance every UAV of the group from the world's values of step k-1.

        w_xi, w_dxi, w_ddxi, w_zeta (rows, 6): frame estimates, their rates and
        accelerations, and max-distance states of the agents the CSRs name (the leader's
        zeta row is unused); w_veh (rows, 12): true states, read by leader_follower and the
        safety filter; w_age (rows,): the age of each row's state in s (None: all of step k-1).
        """
        dt = self.dt
        xi_new, dxi_new = self._xi_new, self._dxi_new
        rows, w = self.rows, self.weights
        if self.isolated_steps.any():
            self._hold_when_isolated_too_long(w_dxi)
        if self.law in ("ren", "first_order"):
            self._consensus(w_xi, w_dxi, w_ddxi, w, self.own_weights, xi_new, dxi_new, self.ddxi)
        else:  # leader_follower: no consensus; the leader UAV follows the VL's prediction
            vl = self.lf.vl_row
            xi_new[:] = w_xi[vl] + dt * w_dxi[vl]
            dxi_new[:] = w_dxi[vl]
            self.ddxi[:] = w_ddxi[vl]
        if self._ramp.any():
            self._fade_in(w_xi, w_dxi, w_ddxi)
        desired_states(xi_new, dxi_new, self.ddxi, self.r_rel, self.r_d, self.v_d, self.a_d)
        if self.law == "leader_follower" and self.lf.followers.size:
            lr, f = self.lf.leader_row, self.lf.followers
            self.r_d[f], self.v_d[f], self.a_d[f] = follower_setpoints(
                w_veh[lr, :3], w_veh[lr, 3:6], w_xi[lr], w_dxi[lr], self.lf.offsets)
        maxdist_step(w_zeta, rows, self.ucsr.ptr, self.ucsr.idx, self._zeta_new)
        da = None if self.safety is None else self.safety.corrections(
            self.veh, self.r_d, self.v_d, self.a_d, self.p, w_veh, w_age)
        if da is None:  # no correction: the filter-free computation, bit for bit
            step_vehicles(self.veh, self.r_d, self.v_d, self.a_d, self.p, dt, self.substeps, self.u, self.cmd)
        else:
            step_vehicles_corrected(self.veh, self.r_d, self.v_d, self.a_d, self.p, dt, self.substeps, self.u,
                                    self.cmd, da)
        self.xi, self._xi_new = xi_new, self.xi
        self.dxi, self._dxi_new = dxi_new, self.dxi
        self.zeta, self._zeta_new = self._zeta_new, self.zeta


    def _consensus(self, w_xi: np.ndarray, w_dxi: np.ndarray, w_ddxi: np.ndarray, weights: np.ndarray,
                   own: np.ndarray, xi: np.ndarray, dxi: np.ndarray, ddxi: np.ndarray) -> None:
        """One step of the consensus law with these neighbour and own-rate weights: the paper's
        ren_step while no row has an own-rate weight, so a fault-free run is that law bit for bit."""
        c = self.ccsr
        if self.law == "first_order":
            pinned_step(w_xi, w_dxi, self.rows, c.ptr, c.idx, weights, self.kappa, self.dt, xi, dxi, ddxi)
        elif own.any():
            ren_step_own_weighted(w_xi, w_dxi, w_ddxi, self.rows, c.ptr, c.idx, weights, self.kappa, self.dt,
                                  own, xi, dxi, ddxi)
        else:
            ren_step(w_xi, w_dxi, w_ddxi, self.rows, c.ptr, c.idx, weights, self.kappa, self.dt, xi, dxi, ddxi)

    def _own_weights(self, weights: np.ndarray) -> np.ndarray:
        """Each row's own-rate weight: consensus.rate_self_weight plus the weight of its neighbours
        (the leader included) left out now. The plain law on a group cut off from the leader, or on
        a path or ring a drop leaves behind, has a rate mode at -1 and diverges at any kappa (seen:
        the paper's uav_4..uav_6 while uav_1 was paused); the rate a lost neighbour fed forward is
        the row's own instead, which keeps every rate mode off -1 (docs/DESIGN.md, consensus under
        drops)."""
        c = self.ccsr
        m = self.rows.size
        lost = np.bincount(np.repeat(np.arange(m), np.diff(c.ptr)), weights=c.w - weights, minlength=m)
        return self.rate_self_weight + lost

    def drop(self, world_rows: set[int]) -> None:
        """Leave these world rows (neighbours that stopped publishing) out of the consensus
        and of the safety filter."""
        if self.safety is not None:
            self.safety.drop(world_rows)
        c = self.ccsr
        for q, j in enumerate(c.idx):
            if int(j) in world_rows:
                self.weights[q] = 0.0
        self.own_weights = self._own_weights(self.weights)
        for r in range(self.rows.size):
            if self.weights[c.ptr[r]:c.ptr[r + 1]].sum() == 0.0 and self.isolated_steps[r] == 0:
                self.isolated_steps[r] = 1

    def restore(self, world_rows: set[int]) -> None:
        """Take neighbours that reappeared back into the consensus and the safety filter."""
        if self.safety is not None:
            self.safety.restore(world_rows)
        c = self.ccsr
        for q, j in enumerate(c.idx):
            if int(j) in world_rows:
                if self.weights[q] == 0.0 and c.w[q] > 0.0:  # back after a drop: faded in (_fade_in)
                    self._ramp[q] = 1
                self.weights[q] = c.w[q]
        self.own_weights = self._own_weights(self.weights)
        for r in range(self.rows.size):
            if self.weights[c.ptr[r]:c.ptr[r + 1]].sum() > 0.0:
                if self.isolated_steps[r]:
                    self._held[r] = self.dxi[r]
                self.isolated_steps[r] = 0

    def rejoin(self, w_xi: np.ndarray, w_dxi: np.ndarray, w_ddxi: np.ndarray, w_zeta: np.ndarray,
               veh: np.ndarray) -> None:
        """A restarted UAV takes its step-k state from its neighbours' step k-1 values.

        Frame estimate: the consensus-weighted mean of the neighbours' (and the leader's)
        estimates, one step along their rates, with their mean rate and acceleration, so
        the newcomer starts where the consensus already is instead of at xi_r(0). Extent:
        the max/min of its own r_rel with the neighbours' zeta (what max-distance consensus
        has spread). Vehicle: `veh` (its last known true state). No neighbour: ValueError.
        """
        c, w = self.ccsr, self.weights
        for r in range(self.rows.size):
            q = slice(c.ptr[r], c.ptr[r + 1])
            wr, nb = w[q], c.idx[q]
            eta = wr.sum()
            if eta == 0.0:
                raise ValueError("a UAV rejoins from its neighbours' state, and none of them is there")
            self.dxi[r] = wr @ w_dxi[nb] / eta
            self.ddxi[r] = wr @ w_ddxi[nb] / eta
            self.xi[r] = wr @ (w_xi[nb] + self.dt * w_dxi[nb]) / eta
        own = w_zeta.copy()
        own[self.rows] = np.hstack([self.r_rel, self.r_rel])
        maxdist_step(own, self.rows, self.ucsr.ptr, self.ucsr.idx, self.zeta)
        desired_states(self.xi, self.dxi, self.ddxi, self.r_rel, self.r_d, self.v_d, self.a_d)
        self.veh[:] = veh
        self.isolated_steps[:] = 0

    def _fade_in(self, w_xi: np.ndarray, w_dxi: np.ndarray, w_ddxi: np.ndarray) -> None:
        """Neighbours restored after a drop come back over ramp_steps, not in one step: a row with
        one blends the law's step with its step without them, by the fraction n / ramp_steps of
        the ramp done (Ren's rate is algebraic in the estimate differences, so full weight at once
        is a jump of the rate; docs/DESIGN.md). Without them an isolated row keeps the rate it had
        when they came back (not its blended output, which would make the fade a low-pass filter)."""
        c, rows, fading = self.ccsr, self.rows, self._ramp > 0
        without = np.where(fading, 0.0, self.weights)
        xi, dxi, ddxi = np.empty_like(self._xi_new), np.empty_like(self._dxi_new), np.empty_like(self.ddxi)
        if self.law in ("ren", "first_order"):
            self._consensus(w_xi, w_dxi, w_ddxi, without, self._own_weights(without), xi, dxi, ddxi)
        else:  # leader_follower: no consensus weights to fade
            self._ramp[:] = 0
            return
        for r in range(rows.size):
            q = slice(c.ptr[r], c.ptr[r + 1])
            n = self._ramp[q]
            if n.any():
                if without[q].sum() == 0.0:  # isolated without them: the rate it held, not its own output
                    xi[r], dxi[r], ddxi[r] = w_xi[rows[r]] + self.dt * self._held[r], self._held[r], 0.0
                a = n[n > 0].min() / self.ramp_steps
                self._xi_new[r] = a * self._xi_new[r] + (1.0 - a) * xi[r]
                self._dxi_new[r] = a * self._dxi_new[r] + (1.0 - a) * dxi[r]
                self.ddxi[r] = a * self.ddxi[r] + (1.0 - a) * ddxi[r]
        self._ramp[fading] += 1
        self._ramp[self._ramp >= self.ramp_steps] = 0

    def _hold_when_isolated_too_long(self, w_dxi: np.ndarray) -> None:
        """Past HOLD_HORIZON_S without any input, stop extrapolating: hold the estimate."""
        limit = int(round(HOLD_HORIZON_S / self.dt))
        for r in np.flatnonzero(self.isolated_steps):
            self.isolated_steps[r] += 1
            if self.isolated_steps[r] > limit:
                w_dxi[self.rows[r]] = 0.0


@dataclass
class LeaderOutputs:
    xi_c: np.ndarray
    dxi_c: np.ndarray
    ddxi_c: np.ndarray
    u_r: np.ndarray
    c_a: np.ndarray
    status: int


class LeaderAgent:
    """The virtual leader's step: reference controller with QP, or a plain pass-through of xi_r."""

    def __init__(self, reference: ReferenceTrajectory, settings: ReferenceCtrlSettings,
                 vehicle_packed: np.ndarray, dt: float, steps: int):
        self.dt = dt
        t = np.arange(steps + 1) * dt
        self.xi_r, self.dxi_r, self.ddxi_r = reference.sample(t)
        self.controller = None
        if settings.enabled:
            from uav_reference_ctrl.leader import VirtualLeader  # OSQP: only the leader loads it

            self.controller = VirtualLeader(settings, vehicle_packed, self.xi_r[0], self.dxi_r[0])
        self.xi_c, self.dxi_c = self.xi_r[0].copy(), self.dxi_r[0].copy()

    def step(self, k: int, zetas: np.ndarray, rows: np.ndarray) -> LeaderOutputs:
        """Controlled reference of step k from the zeta of the linked UAVs at step k-1."""
        if self.controller is None:
            self.xi_c, self.dxi_c = self.xi_r[k], self.dxi_r[k]
            acc = self.ddxi_r[k - 1]
            return LeaderOutputs(self.xi_c, self.dxi_c, acc, acc, np.zeros(6), STATUS_INACTIVE)
        vl = self.controller
        out = vl.step(self.dt, self.xi_r[k - 1], self.dxi_r[k - 1], self.ddxi_r[k - 1], combine(zetas, rows))
        self.xi_c, self.dxi_c = vl.xi.copy(), vl.dxi.copy()
        return LeaderOutputs(self.xi_c, self.dxi_c, out.ddxi_c, out.u_r, out.c_a, out.status)
