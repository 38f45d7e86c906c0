"""Drawn layouts for random scenarios: formation shapes and communication graphs (uav_sim.config.draws)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uav_sim.config.generate import formation as base_formation
from uav_sim.config.generate import graph as base_graph

SHAPES = ("line", "circle", "grid", "cloud", "cube", "sphere")
GRAPHS = ("tree", "ring", "near", "random")


def _cube(n: int, spacing: float) -> np.ndarray:
    """3-D grid of ceil(n^(1/3)) per side, filled layer by layer, centred."""
    side = max(1, math.ceil(round(n ** (1 / 3), 9)))
    idx = np.arange(n)
    pts = np.column_stack([idx // (side * side), (idx // side) % side, idx % side]) * spacing
    return pts - pts.mean(axis=0)


def _cloud(n: int, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Uniform points in a box (flattened by a random factor), every pair >= 0.8 x spacing apart."""
    floor = 0.8 * spacing
    flat = rng.uniform(0.3, 1.0)
    side = 1.6 * spacing * (n / flat) ** (1 / 3)
    while True:
        extent = np.array([side, side, side * flat])
        pts: list[np.ndarray] = []
        for _ in range(200 * n):
            p = rng.uniform(-extent / 2, extent / 2)
            if all(np.linalg.norm(p - q) >= floor for q in pts):
                pts.append(p)
                if len(pts) == n:
                    arr = np.array(pts)
                    return arr - arr.mean(axis=0)
        side *= 1.2  # too crowded: a larger box


def draw_formation(shape: str, n: int, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) offsets of one of SHAPES, centred; no pair closer than draws.MIN_SPACING for spacing >= 0.8 m."""
    if shape == "cloud":
        return _cloud(n, spacing, rng)
    if shape == "cube":
        return _cube(n, spacing)
    if shape in ("line", "circle", "grid", "sphere"):
        return base_formation(n, shape, spacing)
    raise ValueError(f"unknown shape {shape!r} (expected one of {', '.join(SHAPES)})")


def _components(n: int, edges: set[tuple[int, int]]) -> np.ndarray:
    """Connected-component label of every UAV."""
    label = np.arange(n)

    def find(i: int) -> int:
        while label[i] != i:
            label[i] = label[label[i]]
            i = int(label[i])
        return i

    for i, j in edges:
        label[find(i)] = find(j)
    return np.array([find(i) for i in range(n)])


def _near_graph(pts: np.ndarray, k: int) -> list[tuple[int, int]]:
    """Each UAV linked to its k nearest, then the components joined by their shortest links."""
    n = len(pts)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    np.fill_diagonal(d, np.inf)
    edges = {tuple(sorted((i, int(j)))) for i in range(n) for j in np.argsort(d[i], kind="stable")[:k]}
    while True:
        comp = _components(n, edges)
        if len(set(comp.tolist())) == 1:
            return sorted(edges)
        cross = np.where(comp[:, None] != comp[None], d, np.inf)
        i, j = np.unravel_index(int(np.argmin(cross)), cross.shape)
        edges.add((min(int(i), int(j)), max(int(i), int(j))))


def draw_graph(pts: np.ndarray, kind: str, spacing: float, rng: np.random.Generator
               ) -> tuple[list[tuple[int, int]], list[int], dict[str, Any]]:
    """(edges, leader UAVs, details), 0-based; connected, with 1-3 leader links."""
    n = len(pts)
    details: dict[str, Any] = {}
    if kind == "near":
        k = int(rng.integers(1, 4))
        details["k"] = k
        edges, leader = _near_graph(pts, min(k, n - 1)), [int(rng.integers(n))]
    elif kind in ("tree", "ring", "random"):
        edges, leader = base_graph(pts, kind, spacing, rng)
        edges = [(min(a, b), max(a, b)) for a, b in edges]
    else:
        raise ValueError(f"unknown graph {kind!r} (expected one of {', '.join(GRAPHS)})")
    links = min(int(rng.integers(1, 4)), n)
    others = [i for i in range(n) if i not in leader]
    leader = sorted(leader + [int(i) for i in rng.choice(others, size=links - len(leader), replace=False)])
    return sorted(set(edges)), leader, details
