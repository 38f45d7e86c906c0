"""One group per UAV over its own local world reproduces the engine bit for bit.

This is the distributed algorithm without DDS: every UAV steps alone from the values its
neighbours "published" at step k-1, exactly as a ROS node does.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import CONFIG
from uav_msgs_py.odometry_frames import as_heard
from uav_sim.config.scenario import load_scenario
from uav_sim.config.variants import VARIANTS, load_variant
from uav_sim.core.agents import LeaderAgent
from uav_sim.core.plan import uav_subscriptions
from uav_sim.core.wiring import uav_group, uav_wiring
from uav_sim.engine.inproc import run


def heard(veh: np.ndarray) -> np.ndarray:
    out = np.empty_like(veh)
    as_heard(veh, out)
    return out[0]


def run_message_passing(s):
    n, K = s.n, s.steps
    wirings = [uav_wiring(s, i) for i in range(n)]
    groups = [uav_group(s, w) for w in wirings]
    leader = LeaderAgent(s.reference, s.ref_ctrl, s.vehicle.packed(), s.dt, K)
    pos = np.zeros((K + 1, n, 3))

    def published():  # the state as a neighbour decodes it from the Odometry
        return {i: (g.xi[0].copy(), g.dxi[0].copy(), g.ddxi[0].copy(), g.zeta[0].copy(), heard(g.veh))
                for i, g in enumerate(groups)}

    last = published()
    last_leader = (leader.xi_c.copy(), leader.dxi_c.copy(), np.zeros(6))
    pos[0] = [g.veh[0, :3] for g in groups]
    linked = np.flatnonzero(s.graph.leader_links)
    for k in range(1, K + 1):
        zetas = np.array([last[j][3] for j in linked])
        out = leader.step(k, zetas, np.arange(len(linked), dtype=np.int64))
        for w, g in zip(wirings, groups, strict=True):
            rows = len(w.world)
            wx, wd, wdd, wz = (np.zeros((rows, 6)) for _ in range(4))
            wv = np.zeros((rows, 12))
            for r, agent in enumerate(w.world):
                if agent == n:
                    wx[r], wd[r], wdd[r] = last_leader
                else:
                    wx[r], wd[r], wdd[r], wz[r], wv[r] = last[agent]
            g.step(wx, wd, wdd, wz, wv)
        last = published()
        last_leader = (leader.xi_c.copy(), leader.dxi_c.copy(), out.ddxi_c.copy())
        pos[k] = [g.veh[0, :3] for g in groups]
    return pos


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
def test_per_uav_stepping_equals_the_engine(variant):
    s, _ = load_variant(CONFIG / "paper.yaml", variant, ["duration=3.0"])
    engine = run(s, variant)
    np.testing.assert_array_equal(run_message_passing(s), engine.pos)


def test_wiring_of_the_paper_graph():
    off = ["safety.enabled=false"]  # the consensus graph alone; the safety filter hears every UAV
    s, _ = load_variant(CONFIG / "paper.yaml", "ref_pd", off)
    w1 = uav_wiring(s, 0)
    assert w1.world == (0, 1, 2, 5, 6) and w1.hears_leader and w1.uav_inputs == (1, 2, 5)
    w5 = uav_wiring(s, 4)
    assert w5.world == (4, 3) and not w5.hears_leader
    lf, _ = load_variant(CONFIG / "paper.yaml", "leader_follower", off)
    w5lf = uav_wiring(lf, 4)
    assert w5lf.world == (4, 0, 3, 6) and w5lf.leader_follower.leader_row == 1


def test_safety_wiring_hears_every_uav_for_state_only():
    s = load_scenario(CONFIG / "paper.yaml", ["safety.enabled=true", "safety.hear=all"])
    w5 = uav_wiring(s, 4)
    assert w5.world == (4, 0, 1, 2, 3, 5) and [w5.world[r] for r in w5.safety] == [0, 1, 2, 3, 5]
    subs = uav_subscriptions(s, 4, lockstep=True)
    assert "/uav_1/state" in subs and "/uav_1/consensus" not in subs and "/uav_1/maxdist" not in subs
    assert {"/uav_4/consensus", "/uav_4/maxdist", "/uav_4/state"} <= set(subs)
    nb, _ = load_variant(CONFIG / "paper.yaml", "ref_pd", ["safety.enabled=true", "safety.hear=neighbours"])
    assert uav_wiring(nb, 4).world == (4, 3) and uav_wiring(nb, 4).safety == (1,)


def test_the_default_safety_wiring_hears_the_graph_neighbours_and_the_uavs_near_in_the_formation():
    """hear near (the default): the paper line's 0.8 m pairs 2-3, 3-4 and 5-6 are not graph
    neighbours, yet they are the pairs that can touch; 1.6 m apart is beyond near_m (1.2 m)."""
    from uav_sim.core.wiring import safety_heard

    s = load_scenario(CONFIG / "paper.yaml")
    assert s.safety.enabled and s.safety.hear == "near"
    heard = [safety_heard(s, i) for i in range(s.n)]
    assert heard == [[1, 2, 5], [0, 2], [0, 1, 3], [2, 4, 5], [3, 5], [0, 3, 4]]
    assert all(i in heard[j] for i in range(s.n) for j in heard[i])  # symmetric: both sides filter
    wide = load_scenario(CONFIG / "paper.yaml", ["safety.near_m=1.7"])
    assert safety_heard(wide, 0) == [1, 2, 5]  # 1-3 at 1.6 m was a graph edge already
    assert safety_heard(wide, 1) == [0, 2, 3]
    w3 = uav_wiring(s, 2)
    assert [w3.world[r] for r in w3.safety] == [0, 1, 3]
    assert "/uav_4/state" in uav_subscriptions(s, 2, lockstep=True)
    assert "/uav_4/consensus" not in uav_subscriptions(s, 2, lockstep=True)
