"""The load-time consensus check: its spectral radius against a direct simulation of the law,
`auto` against the paper's law, and refusal of an explicit setting that diverges."""

from __future__ import annotations

import numpy as np
import pytest

from uav_consensus.consensus import ren_step, ren_step_self_weighted
from uav_consensus.graph import FormationGraph
from uav_consensus.stability import auto_self_weight, spectral_radius
from uav_sim.config.draws import draw_scenarios
from uav_sim.config.generate import formation, graph
from uav_sim.config.scenario import ConfigError, parse_scenario


def _graphs(seed: int, count: int) -> list[FormationGraph]:
    """Graphs of the kinds users write: generated shapes and graphs, plus drawn scenarios'."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        n = int(rng.integers(3, 16))
        shape = ("line", "grid", "circle", "sphere")[k % 4]
        kind = ("tree", "ring", "random")[k % 3]
        edges, leader = graph(formation(n, shape, 1.0), kind, 1.0, rng)
        out.append(FormationGraph.from_edges(n, edges, leader))
    for doc, _ in draw_scenarios(seed, count):
        g = doc["graph"]
        n = len(doc["formation"])
        out.append(FormationGraph.from_edges(n, [(i - 1, j - 1) for i, j in g["edges"]],
                                             [i - 1 for i in g["leader"]]))
    return out


def _simulated_growth(g: FormationGraph, kappa: float, dt: float, weight: float, steps: int = 3000) -> float:
    """Per-step growth of [xi; xi'] under the very kernels the engine runs, leader at rest."""
    n = g.n
    rng = np.random.default_rng(0)
    xi, dxi, ddxi = np.zeros((n + 1, 6)), np.zeros((n + 1, 6)), np.zeros((n + 1, 6))
    xi[:n], dxi[:n] = rng.normal(size=(n, 6)), rng.normal(size=(n, 6))
    c = g.consensus_csr()
    rows = np.arange(n)
    xo, do, ao = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    norms = []
    for _ in range(steps):
        if weight > 0:
            ren_step_self_weighted(xi, dxi, ddxi, rows, c.ptr, c.idx, c.w, kappa, dt, weight, xo, do, ao)
        else:
            ren_step(xi, dxi, ddxi, rows, c.ptr, c.idx, c.w, kappa, dt, xo, do, ao)
        xi[:n], dxi[:n] = xo, do
        norm = float(np.sqrt((xi[:n] ** 2).sum() + (dxi[:n] ** 2).sum()))
        norms.append(norm)
        if norm > 1e100 or norm < 1e-200:
            break
        if norm > 1e50 or norm < 1e-50:  # rescale: growth per step is what counts
            xi[:n] /= norm
            dxi[:n] /= norm
            norms = [x / norm for x in norms]
    half = len(norms) // 2
    return (norms[-1] / norms[half]) ** (1.0 / (len(norms) - 1 - half))


@pytest.mark.slow
@pytest.mark.parametrize("weight_rule", ["plain", "auto"])
def test_spectral_radius_predicts_what_the_simulated_law_does(weight_rule):
    """Divergence exactly where the simulation diverges: the simulated growth per step equals
    the spectral radius, on both sides of 1."""
    diverging = converging = 0
    for g in _graphs(seed=7, count=12):
        kappa, dt = 5.0, 0.01
        weight = 0.0 if weight_rule == "plain" else auto_self_weight(g, kappa, dt)[0]
        rho = spectral_radius(g, kappa, dt, weight)
        growth = _simulated_growth(g, kappa, dt, weight)
        assert growth == pytest.approx(rho, abs=2e-3), (g.edges(), weight)
        if abs(rho - 1.0) > 2e-3:
            assert (growth > 1.0) == (rho > 1.0)
            diverging += rho > 1.0
            converging += rho < 1.0
    if weight_rule == "plain":  # the set has both kinds, so the check is tested on both sides
        assert diverging >= 3 and converging >= 3
    else:
        assert diverging == 0


@pytest.mark.slow
def test_auto_is_stable_and_never_worse_than_the_paper_law():
    for g in _graphs(seed=11, count=20):
        for kappa in (2.0, 5.0, 20.0):
            weight, rho = auto_self_weight(g, kappa, 0.01)
            plain = spectral_radius(g, kappa, 0.01)
            assert rho < 1.0 and rho <= plain + 1e-12
            assert (weight == 0.0) == (plain <= np.exp(-0.01) or plain <= rho)


GRID9 = {  # 3x3 grid, rows and columns joined (bipartite), leader at the centre: the paper's law diverges
    "name": "grid9", "vehicle": "petit2016", "duration": 1.0, "dt": 0.01,
    "formation": [[x, y, 0] for x in (-1, 0, 1) for y in (-1, 0, 1)],
    "graph": {"edges": [[1, 2], [2, 3], [4, 5], [5, 6], [7, 8], [8, 9], [1, 4], [4, 7], [2, 5], [5, 8], [3, 6],
                        [6, 9]], "leader": [5]},
    "reference": {"start": [0] * 6, "accel": [[0, 0.5, [0, 0, 0, 1.0, 0, 0]]]},
}


def _grid9(**consensus) -> dict:
    return {**GRID9, "consensus": consensus} if consensus else dict(GRID9)


def test_an_unstable_explicit_setting_is_refused_with_the_radius_and_the_fix():
    with pytest.raises(ConfigError) as err:
        parse_scenario(_grid9(rate_self_weight=0), "grid9.yaml")
    text = str(err.value)
    assert "spectral radius 1.0156" in text and "rate_self_weight: auto" in text and "--allow-unstable" in text
    assert len(text.splitlines()) == 1
    s = parse_scenario(_grid9(rate_self_weight=0), "grid9.yaml", allow_unstable=True)
    assert s.rate_self_weight == 0.0 and not s.stability.stable and s.allow_unstable
    again = parse_scenario(_grid9(rate_self_weight=0, allow_unstable=True), "grid9.yaml")
    assert again.allow_unstable


def test_the_default_is_auto_and_a_stable_explicit_weight_is_kept():
    s = parse_scenario(_grid9(), "grid9.yaml")
    assert s.stability.auto and s.rate_self_weight > 0 and s.stability.spectral_radius < 1.0
    assert s.stability.plain_spectral_radius > 1.0
    kept = parse_scenario(_grid9(rate_self_weight=0.5), "grid9.yaml")
    assert kept.rate_self_weight == 0.5 and not kept.stability.auto and kept.stability.stable


def test_the_cli_refuses_an_unstable_setting_and_flies_it_with_allow_unstable(tmp_path, capsys):
    import yaml

    from uav_sim.cli import main

    path = tmp_path / "grid9.yaml"
    path.write_text(yaml.safe_dump(_grid9(rate_self_weight=0)))
    assert main(["run", "--config", str(path), "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "spectral radius 1.0156" in err[0]
    assert main(["check", str(path)]) == 2
    capsys.readouterr()
    assert main(["check", str(path), "--allow-unstable", "--json"]) == 1  # it would diverge: said, exit 1
    out = capsys.readouterr()
    assert '"spectral_radius": 1.0156' in out.out and "the consensus diverges" in out.err


@pytest.mark.slow
def test_check_prints_what_a_user_needs_before_flying(capsys):
    import json

    from conftest import PAPER as paper
    from uav_sim.cli import main

    assert main(["check", str(paper), "--json"]) == 0
    f = json.loads(capsys.readouterr().out)
    assert f["spectral_radius"] == pytest.approx(0.98339, abs=1e-5) and f["rate_self_weight"] == 0.0
    assert f["authority_up"][0] == pytest.approx(9.8 * np.tan(0.05)) and f["authority_down"][2] == 9.8
    # the paper's roll asks the outermost UAVs for several times the horizontal authority
    assert f["demand_ratio"][1] > 5 and f["demand_over_s"] > 1.0
    assert f["governor"] == "brake" and f["corrected_steps"] > 0 and f["failed_steps"] == 0
    assert main(["check", str(paper), "--variant", "no_ref"]) == 0
    assert "off in this variant" in capsys.readouterr().out


def test_a_drop_never_leaves_the_uavs_flying_a_diverging_law():
    """Over generated and drawn graphs, every single UAV silent, the virtual leader silent and
    random pairs: the paper's law on what is left diverges in many (a group cut off from the
    leader, a path left behind), the law UAVs fly after a drop (a lost neighbour's weight on the
    UAV's own rate, UavGroup) never does: at most the common-rate mode at 1 of a group without
    the leader. The paper graph with uav_1 silent is one of the cases that diverged."""
    from uav_consensus.stability import radius_after_drop

    rng = np.random.default_rng(11)
    cases = plain_diverging = 0
    for g in _graphs(5, 20):
        for kappa in (1.0, 5.0):
            w, rho = auto_self_weight(g, kappa, 0.01)
            if rho >= 1.0:
                continue
            drops = [({d}, False) for d in range(g.n)] + [(set(), True)]
            drops += [(set(rng.choice(g.n, 2, replace=False).tolist()), False) for _ in range(2)]
            for dropped, leader in drops:
                cases += 1
                assert radius_after_drop(g, kappa, 0.01, w, dropped, leader) <= 1.0 + 1e-6, (g.n, kappa, dropped)
                plain_diverging += radius_after_drop(g, kappa, 0.01, w, dropped, leader, own_lost=False) > 1.0 + 1e-6
    assert cases > 500 and plain_diverging > cases // 10
    from conftest import CONFIG
    from uav_sim.config.scenario import load_scenario

    paper = load_scenario(CONFIG / "paper.yaml")
    assert radius_after_drop(paper.graph, paper.kappa, paper.dt, paper.rate_self_weight, {0}, own_lost=False) > 1.05
