"""Drawn scenarios (uav_sim.config.draws): loadable, as severe as asked, reproducible, connected, spaced."""

from __future__ import annotations

import re
from collections import deque

import numpy as np
import pytest

from uav_consensus.maxdist import global_zeta
from uav_reference_ctrl.accel_model import extreme_points, point_accelerations
from uav_sim.config.draws import GRAPHS, PRESETS, SHAPES, draw_scenario, draw_scenarios
from uav_sim.config.scenario import Scenario, parse_scenario
from uav_sim.core.vehicle import limits_at

SEED, COUNT = 7, 50


@pytest.fixture(scope="module")
def draws():
    return draw_scenarios(SEED, COUNT)


@pytest.fixture(scope="module")
def parsed(draws):
    """Every draw as parse_scenario reads it: as a user's file, no overrides, no allow_unstable."""
    return [(doc, meta, parse_scenario(doc, doc["name"])) for doc, meta in draws]


def _demand(s: Scenario) -> float:
    """The demand ratio recomputed from a parsed scenario, one step at a time with the
    controller's own point model: max over steps, box vertices and x/y/z of |a| / authority."""
    vertices = extreme_points(global_zeta(s.formation), "box8")
    authority = limits_at(np.zeros(3), s.vehicle)[0]
    xi, dxi, ddxi = s.reference.sample(np.arange(s.steps + 1) * s.dt)
    moving = np.flatnonzero(np.any(dxi != 0, axis=1) | np.any(ddxi != 0, axis=1))  # at rest, a = 0
    peak = np.max([np.abs(point_accelerations(xi[k], dxi[k], ddxi[k], vertices)[0]) for k in moving], axis=(0, 1))
    return float((peak / authority).max())


@pytest.mark.slow
def test_every_drawn_scenario_loads_as_written(parsed):
    seen = {"shape": set(), "graph": set(), "preset": set()}
    for doc, meta, s in parsed:
        assert re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", doc["name"])
        assert "consensus" not in doc  # the loader decides the consensus settings
        assert 4 <= s.n <= 24 and s.n == meta["n"]
        assert 12.0 <= s.duration <= 20.0 and s.dt == 0.01
        for key in seen:
            seen[key].add(meta[key])
    assert seen == {"shape": set(SHAPES), "graph": set(GRAPHS), "preset": set(PRESETS)}


@pytest.mark.slow
def test_the_reference_ends_at_rest_with_time_to_settle(parsed):
    for _, _, s in parsed:
        assert max(seg.t_to for seg in s.reference.segments) <= s.duration - 3.0 + 1e-9
        _, v_end, a_end = s.reference.sample(s.duration)
        assert np.abs(v_end).max() < 1e-9 and np.abs(a_end).max() == 0.0


@pytest.mark.slow
def test_demand_ratio_is_the_requested_one(parsed):
    for doc, meta, s in parsed:
        assert 0.5 <= meta["demand"] <= 5.0
        assert _demand(s) == pytest.approx(meta["demand"], rel=0.1), doc["name"]


@pytest.mark.slow
def test_a_fixed_demand_is_met_for_every_shape():
    for shape in SHAPES:
        doc, meta = draw_scenario(np.random.default_rng(3), demand=(3.0, 3.0), shapes=(shape,))
        assert meta["shape"] == shape
        assert _demand(parse_scenario(doc, doc["name"])) == pytest.approx(3.0, rel=0.1)


def test_draws_are_deterministic_for_a_seed(draws):
    again = draw_scenarios(SEED, 5)
    assert again == draws[:5]  # and scenario i does not depend on how many are drawn
    other = draw_scenarios(SEED + 1, 5)
    assert [d for d, _ in other] != [d for d, _ in again]


def test_every_uav_reaches_the_leader(draws):
    for doc, _ in draws:
        n = len(doc["formation"])
        links = {i: set() for i in range(1, n + 1)}
        for a, b in doc["graph"]["edges"]:
            links[a].add(b)
            links[b].add(a)
        leader = doc["graph"]["leader"]
        assert 1 <= len(leader) <= 3 and len(set(leader)) == len(leader)
        seen, queue = set(leader), deque(leader)
        while queue:
            for j in links[queue.popleft()] - seen:
                seen.add(j)
                queue.append(j)
        assert seen == set(links), doc["name"]


def test_no_two_uavs_closer_than_0_6_m(draws):
    full = [draw_scenario(np.random.default_rng(i), sizes=(24, 24), shapes=(shape,))
            for shape in SHAPES for i in range(2)]  # every shape, at 24 UAVs too
    for doc, _ in draws + full:
        f = np.array(doc["formation"])
        d = np.linalg.norm(f[:, None] - f[None], axis=2)[~np.eye(len(f), dtype=bool)]
        assert d.min() >= 0.6, doc["name"]
