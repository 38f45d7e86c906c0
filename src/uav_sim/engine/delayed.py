"""In-process run with a communication delay: the ROS graph's arithmetic, without ROS.

Every UAV steps its own one-UAV group over its own LocalWorld, as a UAV node does, but the
neighbours' messages it reads are `delay_steps` steps older than k-1 (treated as a node
treats a late message); the leader reads the linked UAVs' extents equally late. With
delay_steps = 0 it reproduces the in-process engine to the last bit. It separates what a
delay does to the method from what a loaded machine does to a realtime run: the delay
margin of the consensus gain (benchmarks/delay_margin.py).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from uav_msgs_py.odometry_frames import as_heard
from uav_msgs_py.topics import LEADER_REFERENCE, uav_topic
from uav_sim.config.scenario import Scenario
from uav_sim.core.agents import LeaderAgent
from uav_sim.core.local_world import EXTRAPOLATE_AFTER_STEPS, LocalWorld
from uav_sim.core.wiring import uav_group, uav_wiring


def _heard(veh: np.ndarray) -> np.ndarray:
    """A UAV's state as its neighbours decode it from /uav_i/state (odometry_frames.as_heard)."""
    out = np.empty_like(veh)
    as_heard(veh, out)
    return out[0]


def run_delayed(s: Scenario, delay_steps: int, extrapolate_after: int | None = EXTRAPOLATE_AFTER_STEPS,
                start_positions: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Simulate with every UAV-UAV and UAV-leader message delay_steps late.

    extrapolate_after: the nodes' rule (LocalWorld.fill) by default: messages more than
    this many steps late are moved to step k-1 along their rates; None never, 0 always.
    start_positions (n, 3): the UAVs start hovering there (as uav_sim.engine.inproc.run).
    Returns per-step arrays pos, r_d (K+1, n, 3), xi_r, xi_c, dxi_c, ddxi_c (K+1, 6) and
    qp_status (K+1,), what uav_sim.analysis.metrics.score_scenario takes. The run stops early (the
    rest NaN) once a UAV is more than 1 km off, a diverged formation.
    """
    if delay_steps < 0:
        raise ValueError(f"delay_steps must be >= 0, got {delay_steps}")
    n, K, dt = s.n, s.steps, s.dt
    wirings = [uav_wiring(s, i) for i in range(n)]
    groups = [uav_group(s, w) for w in wirings]
    for i, g in enumerate(groups if start_positions is not None else []):
        g.veh[0, :3] = start_positions[i]
    worlds = [LocalWorld(s, w, extrapolate_after) for w in wirings]
    leader = LeaderAgent(s.reference, s.ref_ctrl, s.vehicle.packed(), dt, K)
    linked = np.flatnonzero(s.graph.leader_links)
    leader_rows = np.arange(linked.size, dtype=np.int64)
    pos, r_d = np.full((K + 1, n, 3), np.nan), np.full((K + 1, n, 3), np.nan)
    xi_c, dxi_c, ddxi_c = (np.full((K + 1, 6), np.nan) for _ in range(3))
    qp_status = np.zeros(K + 1, dtype=np.int64)
    history: deque[dict[str, tuple]] = deque(maxlen=delay_steps + 1)  # published messages by step

    def publish(k: int, ddxi: np.ndarray) -> None:
        msgs = {LEADER_REFERENCE: (k, (leader.xi_c.copy(), leader.dxi_c.copy(), ddxi.copy()))}
        for i, g in enumerate(groups):
            msgs[uav_topic(i, "consensus")] = (k, (g.xi[0].copy(), g.dxi[0].copy(), g.ddxi[0].copy()))
            msgs[uav_topic(i, "maxdist")] = (k, (g.zeta[0].copy(),))
            msgs[uav_topic(i, "state")] = (k, (_heard(g.veh[:1]),))
            pos[k, i], r_d[k, i] = g.veh[0, :3], g.r_d[0]
        xi_c[k], dxi_c[k], ddxi_c[k] = leader.xi_c, leader.dxi_c, ddxi
        history.append(msgs)

    publish(0, np.zeros(6))
    for k in range(1, K + 1):
        heard = history[0]  # step max(0, k-1-delay_steps): the oldest one kept
        zetas = np.array([heard[uav_topic(int(j), "maxdist")][1][0] for j in linked])
        out = leader.step(k, zetas, leader_rows)
        for g, world in zip(groups, worlds, strict=True):
            world.fill(k, g, {t: heard[t] for t in world.row_of_topic})
            world.step(g)
        qp_status[k] = out.status
        publish(k, out.ddxi_c)
        if not np.all(np.abs(pos[k]) < 1e3):
            break
    return {"pos": pos, "r_d": r_d, "xi_r": leader.xi_r, "xi_c": xi_c, "dxi_c": dxi_c, "ddxi_c": ddxi_c,
            "qp_status": qp_status}
