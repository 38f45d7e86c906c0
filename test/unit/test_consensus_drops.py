"""Consensus while neighbours are silent: the formation's estimates stay bounded and come back
to the reference, in the very group step the engine and the nodes run (UavGroup).

The paper graph with uav_1 unheard is the case found in a realtime pause: uav_1 is the only
UAV linked to the leader, so uav_4..uav_6 (a path 6-4-5) lose the leader, and the plain law's
rate mode at -1 made their estimates' accelerations grow 2x every 14 steps (to 1e3 m/s^2)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONFIG
from uav_sim.config.scenario import load_scenario
from uav_sim.core.agents import LeaderAgent
from uav_sim.engine.inproc import make_group


def _fly_with_a_silent_uav(silent: int, k0: int, k1: int, plain: bool) -> tuple[float, float, float]:
    """The paper scenario in which nobody hears UAV `silent` (0-based) from step k0 to k1:
    (largest |xi''| of the others while it is silent, and after, the largest estimate error
    from the leader's at the end). plain: the paper's law on what is left (no own-rate weight)."""
    s = load_scenario(CONFIG / "paper.yaml")
    n, K = s.n, s.steps
    group = make_group(s)
    leader = LeaderAgent(s.reference, s.ref_ctrl, s.vehicle.packed(), s.dt, K)
    leader_rows = np.flatnonzero(s.graph.leader_links).astype(np.int64)
    w_xi, w_dxi, w_ddxi, w_zeta = (np.zeros((n + 1, 6)) for _ in range(4))
    w_veh = np.zeros((n + 1, 12))
    others = [i for i in range(n) if i != silent]
    worst = [0.0, 0.0]
    ddxi_c = np.zeros(6)
    for k in range(K + 1):
        if k:
            out = leader.step(k, w_zeta, leader_rows)
            ddxi_c = out.ddxi_c
            if k == k0:
                group.drop({silent})
                if plain:
                    group.own_weights[:] = 0.0
            if k == k1:
                group.restore({silent})
            group.step(w_xi, w_dxi, w_ddxi, w_zeta, w_veh)
            if k >= k0:
                worst[k >= k1] = max(worst[k >= k1], float(np.abs(group.ddxi[others]).max()))
        w_xi[:n], w_dxi[:n], w_ddxi[:n], w_zeta[:n], w_veh[:n] = group.xi, group.dxi, group.ddxi, group.zeta, group.veh
        w_xi[n], w_dxi[n], w_ddxi[n] = leader.xi_c, leader.dxi_c, ddxi_c
    return worst[0], worst[1], float(np.abs(group.xi - leader.xi_c).max())


@pytest.mark.parametrize("silent", [0, 5])
def test_a_group_cut_off_from_the_leader_stays_bounded_and_rejoins(silent):
    """uav_1 (leader-linked) or uav_6 (cuts 4-5 off from 1) unheard 1.5 s from t = 3 s: while it
    is silent the others' estimate accelerations stay near the reference's (at most 1.57 here);
    when it is heard again the fade-in closes the gap that opened (UAVs cut off from everyone
    held their estimates, HOLD_HORIZON_S), and every estimate is back on the leader's at the end.
    The paper's law on what is left diverges while it is silent."""
    during, after, final = _fly_with_a_silent_uav(silent, 300, 450, plain=False)
    assert during < 2.0 and after < 25.0 and final < 0.05, (during, after, final)
    during_plain, _, _ = _fly_with_a_silent_uav(silent, 300, 450, plain=True)
    assert during_plain > 100.0 * during, (during_plain, during)
