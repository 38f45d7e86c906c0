"""Who listens to whom: the local world of one UAV node, derived from the scenario graph.

A UAV node's world has row 0 for itself, then the agents it hears in ascending id (UAV
neighbours, the leader UAV for leader_follower, the UAVs its safety filter reads the state
of), the virtual leader last. Its neighbour
lists name those rows in the order the engine's whole-formation lists use, so a node's
arithmetic is the engine's to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_consensus.graph import Csr
from uav_sim.config.scenario import Scenario
from uav_sim.core.agents import LeaderFollowerWiring, UavGroup
from uav_sim.core.safety_filter import safety_filter


@dataclass(frozen=True)
class UavWiring:
    uav: int  # 0-based UAV index
    n: int  # UAVs in the formation; agent index n is the virtual leader
    world: tuple[int, ...]  # global agent index of each local row
    consensus: Csr  # one row: what the frame consensus reads
    maxdist: Csr  # one row: what the max-distance consensus reads
    leader_follower: LeaderFollowerWiring | None
    hears_leader: bool  # subscribes to the virtual leader's reference
    safety: tuple[int, ...] = ()  # world rows of the UAVs whose /uav_j/state its safety filter reads

    def row_of(self, agent: int) -> int:
        return self.world.index(agent)

    @property
    def uav_inputs(self) -> tuple[int, ...]:
        """UAVs whose messages this node needs every step."""
        return tuple(a for a in self.world[1:] if a < self.n)


def _one_row(idx: list[int], w: list[float]) -> Csr:
    return Csr(np.array([0, len(idx)], dtype=np.int64), np.array(idx, dtype=np.int64), np.array(w, dtype=float))


def safety_heard(s: Scenario, i: int) -> list[int]:
    """UAVs (0-based, ascending) whose state UAV i's safety filter reads: none when it is off."""
    if not s.safety.enabled:
        return []
    if s.safety.hear == "all":
        return [j for j in range(s.n) if j != i]
    heard = s.graph.adjacency[i] > 0
    if s.safety.hear == "near":  # and the UAVs whose formation places are within near_m of its own
        heard |= np.linalg.norm(s.formation - s.formation[i], axis=1) <= s.safety.near_m
        heard[i] = False
    return [int(j) for j in np.flatnonzero(heard)]


def safety_csr(s: Scenario) -> Csr:
    """The whole-formation engine's safety rows: UAV i reads the world rows of safety_heard(s, i)."""
    rows = [safety_heard(s, i) for i in range(s.n)]
    ptr = np.cumsum([0] + [len(r) for r in rows]).astype(np.int64)
    idx = np.array([j for r in rows for j in r], dtype=np.int64)
    return Csr(ptr, idx, np.ones(idx.size))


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
    heard = safety_heard(s, i)
    world = [i, *sorted(set(neighbours + extra + heard))] + ([n] if hears_leader else [])
    row = {a: r for r, a in enumerate(world)}
    c_idx = [row[j] for j in neighbours] + ([row[n]] if linked else [])
    c_w = [float(s.graph.adjacency[i, j]) for j in neighbours] + ([float(s.graph.leader_links[i])] if linked else [])
    m_idx = [row[j] for j in neighbours]
    if s.law == "leader_follower":
        followers = np.array([] if i == lead else [0], dtype=np.int64)
        offsets = (s.formation[[i]] - s.formation[lead]) if i != lead else np.zeros((0, 3))
        lf = LeaderFollowerWiring(row.get(lead, 0), followers, offsets, row[n])
    return UavWiring(i, n, tuple(world), _one_row(c_idx, c_w), _one_row(m_idx, [1.0] * len(m_idx)), lf, hears_leader,
                     tuple(row[j] for j in heard))


def uav_group(s: Scenario, w: UavWiring) -> UavGroup:
    """The one-UAV group a node steps, over its local world."""
    heard = np.array(w.safety, dtype=np.int64)
    safety = Csr(np.array([0, heard.size], dtype=np.int64), heard, np.ones(heard.size))
    return UavGroup(np.array([0]), s.formation[[w.uav]], s.reference.start, s.law, s.kappa, s.dt, s.substeps,
                    s.vehicle.packed(), w.consensus, w.maxdist, w.leader_follower, s.rate_self_weight,
                    safety_filter(s, safety))
