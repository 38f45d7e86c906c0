"""Who listens to whom: the local world of one UAV node, derived from the scenario graph.

A UAV node's world has row 0 for itself, then the agents it hears (UAV neighbours in
ascending id, the leader UAV for leader_follower, the virtual leader last). Its neighbour
lists name those rows in the order the engine's whole-formation lists use, so a node's
arithmetic is the engine's to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_consensus.graph import Csr
from uav_sim.config.scenario import Scenario
from uav_sim.core.agents import LeaderFollowerWiring, UavGroup


@dataclass(frozen=True)
class UavWiring:
    uav: int  # 0-based UAV index
    n: int  # UAVs in the formation; agent index n is the virtual leader
    world: tuple[int, ...]  # global agent index of each local row
    consensus: Csr  # one row: what the frame consensus reads
    maxdist: Csr  # one row: what the max-distance consensus reads
    leader_follower: LeaderFollowerWiring | None
    hears_leader: bool  # subscribes to the virtual leader's reference

    def row_of(self, agent: int) -> int:
        return self.world.index(agent)

    @property
    def uav_inputs(self) -> tuple[int, ...]:
        """UAVs whose messages this node needs every step."""
        return tuple(a for a in self.world[1:] if a < self.n)


def _one_row(idx: list[int], w: list[float]) -> Csr:
    return Csr(np.array([0, len(idx)], dtype=np.int64), np.array(idx, dtype=np.int64), np.array(w, dtype=float))


def uav_wiring(s: Scenario, i: int) -> UavWiring:
    """Local world and neighbour lists of UAV i (0-based)."""
    n = s.n
    neighbours = [int(j) for j in np.flatnonzero(s.graph.adjacency[i])]
    linked = bool(s.graph.leader_links[i])
    lf = None
    extra: list[int] = []
    lead = int(np.flatnonzero(s.graph.leader_links)[0])
    if s.law == "leader_follower" and i != lead and lead not in neighbours:
        extra = [lead]
    hears_leader = linked or s.law == "leader_follower"
    world = [i, *sorted(neighbours + extra)] + ([n] if hears_leader else [])
    row = {a: r for r, a in enumerate(world)}
    c_idx = [row[j] for j in neighbours] + ([row[n]] if linked else [])
    c_w = [float(s.graph.adjacency[i, j]) for j in neighbours] + ([float(s.graph.leader_links[i])] if linked else [])
    m_idx = [row[j] for j in neighbours]
    if s.law == "leader_follower":
        followers = np.array([] if i == lead else [0], dtype=np.int64)
        offsets = (s.formation[[i]] - s.formation[lead]) if i != lead else np.zeros((0, 3))
        lf = LeaderFollowerWiring(row.get(lead, 0), followers, offsets, row[n])
    return UavWiring(i, n, tuple(world), _one_row(c_idx, c_w), _one_row(m_idx, [1.0] * len(m_idx)), lf, hears_leader)


def uav_group(s: Scenario, w: UavWiring) -> UavGroup:
    """The one-UAV group a node steps, over its local world."""
    return UavGroup(np.array([0]), s.formation[[w.uav]], s.reference.start, s.law, s.kappa, s.dt, s.substeps,
                    s.vehicle.packed(), w.consensus, w.maxdist, w.leader_follower, s.rate_self_weight)
