"""The safety filter of a group of UAVs: barrier certificates on the heard UAVs' states.

UavGroup.step calls `SafetyFilter.corrections` after the set-points and before the
vehicles: for each UAV it computes the acceleration the PD would command
(uav_sim.core.vehicle.nominal_accel), filters it against the states of the UAVs it hears
(uav_consensus.safety.safe_accel) and returns the corrections da = a_safe - a_nom, or None
when no UAV's command violates a barrier, so that step is today's computation bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uav_consensus.graph import Csr
from uav_consensus.safety import ESCAPE, PASS, safe_accel
from uav_sim.config.model import SafetySettings, Scenario
from uav_sim.core.vehicle import accel_limits, nominal_accel

# a UAV whose filtered command keeps less than SIDESTEP_BLOCKED of its nominal progress is
# pushed sideways by SIDESTEP_GAIN of the nominal's size (_sidestep) and filtered again
SIDESTEP_BLOCKED, SIDESTEP_GAIN = 0.5, 0.5
HEARD, GHOST = 1, 2  # SafetyFilter.heard: 0 not filtered against, 1 its latest state, 2 a silent UAV


@njit(cache=True)
def _filter_batch(veh: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray, p: np.ndarray,
                  ptr: np.ndarray, idx: np.ndarray, heard: np.ndarray, w_veh: np.ndarray, w_age: np.ndarray,
                  prm: np.ndarray, da: np.ndarray) -> int:
    """da[r] for every UAV r of the batch; returns how many were corrected.

    prm: radius, gamma, a_use, margin, box_x, box_y, box_z (one array: fewer arguments to dispatch).
    """
    radius, gamma, a_use, margin, box = prm[0], prm[1], prm[2], prm[3], prm[4:7]
    a_nom = np.empty(3)
    out = np.empty(3)
    acted = 0
    for r in range(veh.shape[0]):
        da[r, :] = 0.0
        m = 0
        for q in range(ptr[r], ptr[r + 1]):
            m += heard[q] != 0
        if m == 0:
            continue
        P = np.empty((m, 3))
        V = np.empty((m, 3))
        infl = np.empty(m)
        t = 0
        for q in range(ptr[r], ptr[r + 1]):
            if heard[q] == HEARD:
                j = idx[q]
                P[t] = w_veh[j, 0:3]
                V[t] = w_veh[j, 3:6]
                infl[t] = np.sqrt(V[t, 0] ** 2 + V[t, 1] ** 2 + V[t, 2] ** 2) * w_age[j] + margin
                t += 1
            elif heard[q] == GHOST:  # silent: an obstacle at rest where it was last heard
                P[t] = w_veh[idx[q], 0:3]
                V[t] = 0.0
                infl[t] = margin
                t += 1
        nominal_accel(veh[r], r_d[r], v_d[r], a_d[r], p, a_nom)
        p_i, v_i = veh[r, 0:3].copy(), veh[r, 3:6].copy()
        case = safe_accel(a_nom, p_i, v_i, P, V, infl, radius, gamma, a_use, box, out)
        if case == PASS:
            continue
        if case != ESCAPE and _blocked(a_nom, out):  # held behind a UAV in its way: pass it on the right
            biased = a_nom + _sidestep(a_nom, p_i, P)
            safe_accel(biased, p_i, v_i, P, V, infl, radius, gamma, a_use, box, out)
        da[r] = out - a_nom
        acted += 1
    return acted


@njit(cache=True)
def _blocked(a_nom: np.ndarray, a_safe: np.ndarray) -> bool:
    """The filter took away more than half of the nominal command's progress."""
    nn = a_nom[0] ** 2 + a_nom[1] ** 2 + a_nom[2] ** 2
    return nn > 1e-6 and a_safe[0] * a_nom[0] + a_safe[1] * a_nom[1] + a_safe[2] * a_nom[2] < SIDESTEP_BLOCKED * nn


@njit(cache=True)
def _sidestep(a_nom: np.ndarray, p_i: np.ndarray, P: np.ndarray) -> np.ndarray:
    """A push of SIDESTEP_GAIN |a_nom| across the line to the UAV most in the way of a_nom:
    along dp x n (n the world z, or x when dp is near vertical), so the two UAVs of a pair,
    whose dp are opposite, step to opposite sides (a right-hand rule) instead of waiting
    face to face (the barrier's deadlock)."""
    na = np.sqrt(a_nom[0] ** 2 + a_nom[1] ** 2 + a_nom[2] ** 2)
    best, dp = -2.0, np.zeros(3)
    for t in range(P.shape[0]):
        q = p_i - P[t]
        d = np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2)
        if d > 1e-9:
            c = -(q[0] * a_nom[0] + q[1] * a_nom[1] + q[2] * a_nom[2]) / (d * na)  # 1: a_nom points at it
            if c > best:
                best, dp = c, q / d
    side = np.zeros(3)
    if best <= 0.0:
        return side
    if abs(dp[2]) > 0.9:  # dp x e_x
        side[1], side[2] = dp[2], -dp[1]
    else:  # dp x e_z
        side[0], side[1] = dp[1], -dp[0]
    ns = np.sqrt(side[0] ** 2 + side[1] ** 2 + side[2] ** 2)
    return SIDESTEP_GAIN * na * side / ns


class SafetyFilter:
    """Which world rows each UAV of a group filters against, and the filter's parameters."""

    def __init__(self, settings: SafetySettings, csr: Csr, vehicle_packed: np.ndarray, dt: float = 0.01):
        self.settings, self.csr = settings, csr
        # a dropped UAV stays an obstacle at rest at its last position this many steps (a paused
        # node's vehicle is frozen there; one killed is left behind by the moving formation)
        self.ghost_steps = int(round(settings.ghost_s / dt))
        self._ghost_age = np.zeros(csr.idx.size, dtype=np.int64)
        a_pos, a_neg = np.empty((1, 3)), np.empty((1, 3))
        accel_limits(np.zeros((1, 3)), vehicle_packed, a_pos, a_neg)  # at rest: drag shifts both ends
        self.box = settings.accel_share * np.minimum(a_pos[0], -a_neg[0])
        # the acceleration every UAV has in any direction: what an escape from inside Ds uses
        # (a barrier row brakes with the authority along its pair's line, from the box)
        self.a_use = float(self.box.min())
        self.heard = np.full(csr.idx.size, HEARD, dtype=np.int64)  # HEARD, GHOST (silent) or 0 (gone)
        self._prm = np.array([settings.radius_m, settings.gamma, self.a_use, settings.lag_margin_m, *self.box])
        self._no_age = np.zeros(0)
        self.da = np.zeros((csr.ptr.size - 1, 3))
        self.active_steps = 0  # steps in which the filter corrected some UAV of the group

    def corrections(self, veh: np.ndarray, r_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray, p: np.ndarray,
                    w_veh: np.ndarray, w_age: np.ndarray | None) -> np.ndarray | None:
        """da (rows of the group, 3) for this step, or None when no command needs a correction.

        veh: the group's own states (step k-1); w_veh: the world's states of step k-1; w_age
        (world rows,): how old each row's state is, s (None: all current, as in the engine
        and a lockstep graph).
        """
        if self.csr.idx.size == 0:
            return None
        if self._ghost_age.any():
            self._age_ghosts()
        if w_age is None:
            if self._no_age.size != w_veh.shape[0]:
                self._no_age = np.zeros(w_veh.shape[0])
            w_age = self._no_age
        acted = _filter_batch(veh, r_d, v_d, a_d, p, self.csr.ptr, self.csr.idx, self.heard, w_veh, w_age,
                              self._prm, self.da)
        if acted == 0:
            return None
        self.active_steps += 1
        return self.da

    def _age_ghosts(self) -> None:
        """One step older: a silent UAV is an obstacle in ghost_steps steps, then forgotten
        (_ghost_age counts from 1 at the drop)."""
        ghosts = self._ghost_age > 0
        self._ghost_age[ghosts] += 1
        gone = self._ghost_age > self.ghost_steps + 1
        self.heard[gone] = 0
        self._ghost_age[gone] = 0

    def drop(self, world_rows: set[int]) -> None:
        """These rows stopped publishing: each stays an obstacle at rest at its last position for
        ghost_s (settings), then leaves the filter."""
        for q, j in enumerate(self.csr.idx):
            if int(j) in world_rows and self.heard[q] == HEARD:
                self.heard[q] = GHOST if self.ghost_steps > 0 else 0
                self._ghost_age[q] = 1 if self.ghost_steps > 0 else 0

    def restore(self, world_rows: set[int]) -> None:
        """Filter against these rows' states again."""
        for q, j in enumerate(self.csr.idx):
            if int(j) in world_rows:
                self.heard[q] = HEARD
                self._ghost_age[q] = 0


def safety_filter(s: Scenario, csr: Csr) -> SafetyFilter | None:
    """The scenario's filter over these rows, or None when it is off."""
    return SafetyFilter(s.safety, csr, s.vehicle.packed(), s.dt) if s.safety.enabled else None
