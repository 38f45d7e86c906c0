"""Communication graph of the formation: UAV-UAV links plus links to the virtual leader.

Agents are indexed 0..n-1 (UAV i+1) and n (the virtual leader, VL). Config files use
1-based UAV ids; conversion happens once, in the scenario loader.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


class GraphError(ValueError):
    """The graph cannot be used (self-loop, id out of range, an edge given twice, UAV not reachable from the VL)."""


@dataclass(frozen=True)
class Csr:
    """Neighbour lists in compressed-row form: row i's neighbours are idx[ptr[i]:ptr[i+1]]."""

    ptr: np.ndarray
    idx: np.ndarray
    w: np.ndarray

    def neighbours(self, i: int) -> np.ndarray:
        return self.idx[self.ptr[i]:self.ptr[i + 1]]


@dataclass(frozen=True)
class FormationGraph:
    """Undirected UAV graph (adjacency A, n x n) and VL links b (n,), weights 0/1."""

    adjacency: np.ndarray
    leader_links: np.ndarray

    @classmethod
    def from_edges(cls, n: int, edges: list[tuple[int, int]], leader: list[int]) -> FormationGraph:
        """Build from 0-based undirected edges and the 0-based UAVs linked to the VL.

        An edge given twice ([1, 2] and [1, 2] or [2, 1]) is an error: the weights are 0/1, so
        the second would be merged silently, and a file listing it twice likely meant another."""
        a = np.zeros((n, n))
        for i, j in edges:
            if i == j:
                raise GraphError(f"self-loop on UAV {i + 1}")
            for k in (i, j):
                if not 0 <= k < n:
                    raise GraphError(f"UAV id {k + 1} out of range 1..{n}")
            if a[i, j]:
                raise GraphError(f"edge {min(i, j) + 1}-{max(i, j) + 1} given twice")
            a[i, j] = a[j, i] = 1.0
        b = np.zeros(n)
        for i in leader:
            if not 0 <= i < n:
                raise GraphError(f"leader-linked UAV id {i + 1} out of range 1..{n}")
            b[i] = 1.0
        g = cls(a, b)
        unreachable = g.unreachable_from_leader()
        if unreachable:
            names = ", ".join(str(i + 1) for i in unreachable)
            raise GraphError(f"UAV(s) {names} have no path to the virtual leader")
        return g

    @property
    def n(self) -> int:
        return self.adjacency.shape[0]

    def extended_adjacency(self) -> np.ndarray:
        """(n+1) x (n+1) adjacency with the VL as the last node (paper's A_VL)."""
        n = self.n
        a = np.zeros((n + 1, n + 1))
        a[:n, :n] = self.adjacency
        a[:n, n] = self.leader_links
        a[n, :n] = self.leader_links
        return a

    def laplacian(self) -> np.ndarray:
        """Laplacian L = D - A of the UAV-UAV graph."""
        return np.diag(self.adjacency.sum(axis=1)) - self.adjacency

    def eta(self) -> np.ndarray:
        """eta_i = sum_{j=1..n+1} a_ij (degree including the VL link)."""
        return self.adjacency.sum(axis=1) + self.leader_links

    def unreachable_from_leader(self) -> list[int]:
        """UAVs with no path to the VL (empty list when the graph is usable)."""
        seen = set(int(i) for i in np.flatnonzero(self.leader_links))
        queue = deque(seen)
        while queue:
            i = queue.popleft()
            for j in np.flatnonzero(self.adjacency[i]):
                if int(j) not in seen:
                    seen.add(int(j))
                    queue.append(int(j))
        return [i for i in range(self.n) if i not in seen]

    def hops(self, source: int) -> np.ndarray:
        """Breadth-first hop counts from one UAV over UAV-UAV links (-1 = unreachable)."""
        dist = -np.ones(self.n, dtype=int)
        dist[source] = 0
        queue = deque([source])
        while queue:
            i = queue.popleft()
            for j in np.flatnonzero(self.adjacency[i]):
                if dist[j] < 0:
                    dist[j] = dist[i] + 1
                    queue.append(int(j))
        return dist

    def diameter(self) -> int:
        """Longest shortest path between two UAVs (UAV-UAV links only)."""
        d = np.array([self.hops(i) for i in range(self.n)])
        if (d < 0).any():
            raise GraphError("UAV-UAV graph is not connected: diameter undefined")
        return int(d.max())

    def edges(self) -> list[tuple[int, int]]:
        """0-based undirected edges (i < j)."""
        i, j = np.nonzero(np.triu(self.adjacency, 1))
        return list(zip(i.tolist(), j.tolist(), strict=True))

    def ren_spectral_radius(self, kappa: float, dt: float, rate_self_weight: float = 0.0) -> float:
        """Spectral radius of one step of the discrete Ren law: below 1 the estimates converge
        (uav_consensus.stability, where the step matrix and its argument live)."""
        from uav_consensus.stability import spectral_radius

        return spectral_radius(self, kappa, dt, rate_self_weight)

    def consensus_csr(self) -> Csr:
        """Neighbour lists for reference consensus: UAV neighbours and the VL (index n)."""
        ext = self.extended_adjacency()[: self.n]
        return _csr(ext)

    def uav_csr(self) -> Csr:
        """Neighbour lists over UAV-UAV links only (max-distance consensus)."""
        return _csr(self.adjacency)


def _csr(a: np.ndarray) -> Csr:
    ptr = [0]
    idx: list[int] = []
    w: list[float] = []
    for row in a:
        nz = np.flatnonzero(row)
        idx.extend(nz.tolist())
        w.extend(row[nz].tolist())
        ptr.append(len(idx))
    return Csr(np.array(ptr, dtype=np.int64), np.array(idx, dtype=np.int64), np.array(w, dtype=float))
