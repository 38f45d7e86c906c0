"""Scenario generator: N UAVs in a shape, a communication graph, the paper's manoeuvre scaled.

`uav-formation scenario new --n 24 --shape grid --graph tree --out grid24.yaml` writes a
scenario that loads like the hand-written ones. Shapes are centred on the reference
origin with neighbours about `spacing` apart. Graphs always reach the virtual leader:
`tree` is the Euclidean minimum spanning tree with the leader link at the UAV nearest the
centre (fewest hops to everyone), `ring` joins the UAVs in order around the shape with the
leader at UAV 1, `random` adds to the spanning tree each pair closer than 2 spacings with
probability 1/2 and links the leader to a random UAV (both from --seed).

The file leaves consensus.rate_self_weight out: its default, auto, stabilises the paper's
discrete law where it diverges (long paths and rings, uav_consensus.stability), as it does
for a hand-written file.

The manoeuvre is the paper's (translate and climb, roll by 90 degrees and back to rest,
stop climbing), with the roll stretched in time by sqrt(R / 2 m) for a formation of radius
R > 2 m: the outermost UAV's tangential acceleration then stays the paper's, so larger
formations ask the reference controller for the same thing, not for more.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SHAPES = ("line", "grid", "circle", "sphere")
GRAPHS = ("tree", "ring", "random")
PAPER_RADIUS_M = 2.0  # the paper's line: 6 UAVs 0.8 m apart, outermost 2 m from the centre
MAX_UAVS = 1000


def formation(n: int, shape: str, spacing: float) -> np.ndarray:
    """(n, 3) offsets r_rel, centred, neighbours about `spacing` apart; UAV 1 first."""
    if shape == "line":  # along y, UAV 1 at +y (as in the paper)
        y = (np.arange(n)[::-1] - (n - 1) / 2) * spacing
        pts = np.column_stack([np.zeros(n), y, np.zeros(n)])
    elif shape == "grid":  # rows of ceil(sqrt(n)) in the x-y plane
        cols = math.ceil(math.sqrt(n))
        idx = np.arange(n)
        pts = np.column_stack([(idx // cols) * spacing, (idx % cols) * spacing, np.zeros(n)])
    elif shape == "circle":  # in the x-y plane, adjacent UAVs `spacing` apart along the chord
        if n == 1:
            pts = np.zeros((1, 3))
        else:
            radius = spacing / (2 * math.sin(math.pi / n))
            a = 2 * math.pi * np.arange(n) / n
            pts = np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)])
    elif shape == "sphere":  # Fibonacci lattice, scaled so that the closest two are `spacing` apart
        if n == 1:
            pts = np.zeros((1, 3))
        else:
            i = np.arange(n) + 0.5
            z = 1 - 2 * i / n
            a = math.pi * (1 + math.sqrt(5)) * i
            r = np.sqrt(1 - z * z)
            unit = np.column_stack([r * np.cos(a), r * np.sin(a), z])
            d = np.linalg.norm(unit[:, None] - unit[None], axis=2)
            pts = unit * spacing / d[~np.eye(n, dtype=bool)].min()
    else:
        raise ValueError(f"unknown shape {shape!r} (expected one of {', '.join(SHAPES)})")
    return pts - pts.mean(axis=0)


def _spanning_tree(pts: np.ndarray) -> list[tuple[int, int]]:
    """Prim's Euclidean minimum spanning tree (0-based edges); ties broken by index."""
    n = len(pts)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    inside = np.zeros(n, dtype=bool)
    inside[0] = True
    best, parent = d[0].copy(), np.zeros(n, dtype=int)
    edges = []
    for _ in range(n - 1):
        j = int(np.argmin(np.where(inside, np.inf, best)))
        edges.append((int(parent[j]), j))
        inside[j] = True
        closer = d[j] < best
        best[closer], parent[closer] = d[j][closer], j
    return edges


def graph(pts: np.ndarray, kind: str, spacing: float, rng: np.random.Generator) -> tuple[list, list[int]]:
    """(edges, leader UAVs), 0-based; connected, and reaching the virtual leader."""
    n = len(pts)
    if kind == "tree":
        return _spanning_tree(pts), [int(np.argmin(np.linalg.norm(pts, axis=1)))]
    if kind == "ring":
        if n < 3:
            return [(i, i + 1) for i in range(n - 1)], [0]
        c = pts.mean(axis=0)
        # around the shape: by angle in its widest plane (a line: along itself)
        _, _, vt = np.linalg.svd(pts - c)
        u, v = (pts - c) @ vt[0], (pts - c) @ vt[1]
        order = np.lexsort((u, np.arctan2(v, u))) if np.ptp(v) > 1e-9 else np.argsort(-u)
        return [(int(order[i]), int(order[(i + 1) % n])) for i in range(n)], [0]
    if kind == "random":
        edges = set(tuple(sorted(e)) for e in _spanning_tree(pts))
        d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        for i in range(n):
            for j in range(i + 1, n):
                if d[i, j] < 2 * spacing and rng.random() < 0.5:
                    edges.add((i, j))
        return sorted(edges), [int(rng.integers(n))]
    raise ValueError(f"unknown graph {kind!r} (expected one of {', '.join(GRAPHS)})")


def manoeuvre(radius: float) -> tuple[list, float]:
    """The paper's reference accelerations with the roll stretched for a large formation; (accel, duration)."""
    s = math.ceil(max(1.0, math.sqrt(radius / PAPER_RADIUS_M)) * 100) / 100  # whole steps of dt = 0.01 s
    roll = math.pi / 2 / (s * s)  # rad/s^2 for s seconds, then back: 90 degrees in all
    t_roll = 4.0
    t_stop = t_roll + 2 * s + 2.0
    accel = [[0.0, 2.0, [0.5, 0.0, 1.5, 0.0, 0.0, 0.0]],
             [t_roll, t_roll + s, [0.0, 0.0, 0.0, roll, 0.0, 0.0]],
             [t_roll + s, t_roll + 2 * s, [0.0, 0.0, 0.0, -roll, 0.0, 0.0]],
             [t_stop, t_stop + 2.0, [0.0, 0.0, -1.5, 0.0, 0.0, 0.0]]]
    return accel, t_stop + 4.0


def new_scenario(n: int, shape: str, spacing: float, graph_kind: str, seed: int,
                 vehicle: str = "drones2024", name: str | None = None) -> dict[str, Any]:
    """A scenario document (plain data, as YAML would load it)."""
    if not 1 <= n <= MAX_UAVS:
        raise ValueError(f"--n must be 1..{MAX_UAVS}, got {n}")
    if not (math.isfinite(spacing) and spacing >= 0.3):
        raise ValueError(f"--spacing must be at least 0.3 m (0.2 m is the separation floor), got {spacing}")
    pts = formation(n, shape, spacing)
    edges, leader = graph(pts, graph_kind, spacing, np.random.default_rng(seed))
    accel, duration = manoeuvre(float(np.linalg.norm(pts, axis=1).max()))
    return {
        "name": name or f"{shape}{n}-{graph_kind}",
        "vehicle": vehicle,
        "duration": round(duration, 6),
        "dt": 0.01,
        "formation": [[round(float(x), 6) for x in p] for p in pts],
        "graph": {"edges": [[a + 1, b + 1] for a, b in edges], "leader": [i + 1 for i in leader]},
        "reference": {"start": [0, 0, 0, 0, 0, 0], "accel": [[round(a, 6), round(b, 6), v] for a, b, v in accel]},
    }
