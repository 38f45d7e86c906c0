"""Scenario generator (`uav-formation scenario new`): valid, connected, spaced, reproducible."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from uav_sim.cli import main
from uav_sim.config.generate import GRAPHS, SHAPES, manoeuvre, new_scenario
from uav_sim.config.scenario import load_scenario


def _write(tmp_path, *args: str) -> tuple[int, str]:
    out = tmp_path / "gen.yaml"
    code = main(["scenario", "new", *args, "--out", str(out)])
    return code, out


@pytest.mark.slow
@pytest.mark.parametrize("shape, graph", list(itertools.product(SHAPES, GRAPHS)))
def test_every_shape_and_graph_loads_connected_and_spaced(shape, graph, tmp_path, capsys):
    for n in (1, 2, 7, 24):
        out = tmp_path / f"{shape}-{graph}-{n}.yaml"
        assert main(["scenario", "new", "--n", str(n), "--shape", shape, "--graph", graph, "--spacing", "0.8",
                     "--out", str(out)]) == 0, capsys.readouterr().err
        s = load_scenario(out)  # load_scenario refuses a graph with no path to the leader
        assert s.n == n and np.allclose(s.formation.mean(axis=0), 0.0, atol=1e-5)
        if n > 1:
            d = np.linalg.norm(s.formation[:, None] - s.formation[None], axis=2)[~np.eye(n, dtype=bool)]
            assert d.min() == pytest.approx(0.8, abs=1e-5), (shape, n)
        edges = s.graph.adjacency.nonzero()
        assert (len(edges[0]) // 2 >= n - 1) and s.graph.leader_links.sum() == 1


def test_the_roll_is_stretched_for_large_formations_but_still_90_degrees():
    small, _ = manoeuvre(2.0)
    big, duration = manoeuvre(8.0)
    assert small[1][:2] == [4.0, 5.0] and small[1][2][3] == pytest.approx(math.pi / 2)
    t0, t1, acc = big[1]
    assert t1 - t0 == pytest.approx(2.0) and acc[3] * (t1 - t0) ** 2 == pytest.approx(math.pi / 2)
    assert acc[3] * 8.0 == pytest.approx(small[1][2][3] * 2.0)  # the outermost UAV's tangential accel
    assert duration == pytest.approx(14.0)


@pytest.mark.slow
def test_where_the_plain_law_diverges_auto_stabilises_it_and_it_flies(tmp_path, capsys):
    """A 24-UAV line joined as a ring: the paper's discrete law diverges (spectral radius
    1.045, J 9e20 in process); the file leaves the weight to `auto`, which stabilises it."""
    from uav_sim.app.inproc import run_inproc

    code, out = _write(tmp_path, "--n", "24", "--shape", "line", "--graph", "ring")
    assert code == 0 and "rate_self_weight auto" in capsys.readouterr().out
    assert "rate_self_weight" not in out.read_text()
    s = load_scenario(out)
    assert s.stability.auto and s.rate_self_weight > 0.0
    assert s.graph.ren_spectral_radius(s.kappa, s.dt) > 1.0 > s.stability.spectral_radius
    flying = run_inproc(str(out), "ref_pd", [], None)
    assert flying["separation_ok"] and flying["final_task_error_m"] < 2.0, flying


def test_seeds_reproduce_and_differ():
    a = new_scenario(24, "grid", 0.8, "random", seed=3)
    assert a == new_scenario(24, "grid", 0.8, "random", seed=3)
    assert a["graph"] != new_scenario(24, "grid", 0.8, "random", seed=4)["graph"]


def test_a_generated_formation_flies(tmp_path):
    from uav_sim.app.inproc import run_inproc

    code, out = _write(tmp_path, "--n", "12", "--shape", "circle", "--graph", "random")
    assert code == 0
    assert load_scenario(out).graph.ren_spectral_radius(5.0, 0.01) < 1.0
    record = run_inproc(str(out), "ref_pd", [], None)
    assert record["separation_ok"] and record["final_task_error_m"] < 0.1, record
    assert record["qp_infeasible_steps"] == 0


@pytest.mark.parametrize("args, message", [
    (["--n", "0"], "--n must be 1..1000"), (["--n", "5", "--spacing", "0.1"], "at least 0.3 m"),
    (["--n", "5", "--spacing", "nan"], "at least 0.3 m"),
])
def test_bad_generator_input_exits_2(args, message, tmp_path, capsys):
    code, out = _write(tmp_path, *args)
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_an_existing_file_is_not_overwritten_without_asking(tmp_path, capsys):
    out = tmp_path / "gen.yaml"
    out.write_text("mine")
    assert main(["scenario", "new", "--n", "3", "--out", str(out)]) == 2
    assert out.read_text() == "mine" and "exists already" in capsys.readouterr().err
    assert main(["scenario", "new", "--n", "3", "--out", str(out), "--overwrite"]) == 0
    assert load_scenario(out).n == 3  # replaced by a scenario that loads


def test_an_empty_name_is_refused(tmp_path, capsys):
    out = tmp_path / "gen.yaml"
    assert main(["scenario", "new", "--n", "3", "--name", " ", "--out", str(out)]) == 2
    assert "--name: is empty" in capsys.readouterr().err and not out.exists()
