"""`uav-formation tune`: objective, tiny runs end to end, bad input."""

from __future__ import annotations

import pytest
import yaml

from conftest import LINE3
from uav_sim.app.inproc import run_inproc
from uav_sim.cli import main
from uav_sim.tuning.search import SPACE, objective, to_params


def test_objective_and_penalties():
    base = {"J_total": 2.0, "recovery_time_s": 1.0, "whole_time_s": 4.0, "final_task_error_m": 0.0,
            "accel_violation_s": 0.0, "qp_infeasible_steps": 0, "min_separation_m": 0.8}
    assert objective(base) == pytest.approx(2.0 + 0.5 + 2.0)
    assert objective({**base, "accel_violation_s": 0.1}) == pytest.approx(4.5 + 2.0)
    assert objective({**base, "min_separation_m": 0.1}) == pytest.approx(4.5 + 10 + 50)
    assert objective({**base, "final_task_error_m": 0.3}) == pytest.approx(7.5)
    assert objective({**base, "J_total": float("nan")}) == 1e9


def test_search_space_maps_to_scenario_keys():
    lows = to_params([d.box[0] for d in SPACE])
    assert lows["consensus.kappa"] == pytest.approx(1.0) and lows["reference_ctrl.limit_margin"] == 0.05
    assert lows["reference_ctrl.weights"] == pytest.approx([0.1] * 6)


@pytest.mark.slow
@pytest.mark.parametrize("optimizer", ["aasca", "aasca-robust", "de", "cmaes", "random"])
def test_tiny_tune_writes_a_file_that_proposed_loads(tmp_path, capsys, optimizer):
    out = tmp_path / "tuned.yaml"
    code = main(["tune", "--config", str(LINE3), "--optimizer", optimizer, "--budget", "12", "--pop-size", "6",
                 "--seed", "3", "--workers", "1", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    doc = yaml.safe_load(out.read_text())
    t = doc["tuning"]
    assert t["optimizer"] == optimizer and t["rollouts"] <= 12 and t["configs"] == [str(LINE3)]
    assert "\n# Made by: uav-formation tune --config " in out.read_text()
    proposed = run_inproc(str(LINE3), "proposed", [], str(out))
    assert proposed["tuned"] == str(out)
    sets = [f"{k}={v}" for k, v in doc["params"].items()]
    same = run_inproc(str(LINE3), "ref_pd", sets, None)
    assert proposed["J_total"] == same["J_total"]
    assert t["objective"] == pytest.approx(objective(same), rel=1e-12)


@pytest.mark.slow
def test_parallel_workers_give_the_same_result(tmp_path, capsys):
    docs = []
    for workers in ("1", "2"):
        out = tmp_path / f"t{workers}.yaml"
        assert main(["tune", "--config", str(LINE3), "--budget", "16", "--pop-size", "8", "--seed", "5",
                     "--workers", workers, "--out", str(out), "--quiet"]) == 0
        docs.append(yaml.safe_load(out.read_text())["params"])
    assert docs[0] == docs[1]


@pytest.mark.parametrize("args,message", [
    (["--budget", "3", "--pop-size", "6"], "at least the population size"),
    (["--workers", "0"], "--workers"),
])
def test_bad_tune_input_exits_2(tmp_path, capsys, args, message):
    code = main(["tune", "--config", str(LINE3), "--out", str(tmp_path / "x.yaml"), "--quiet", *args])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.yaml").exists()


def test_bad_scenario_stops_tune(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\n")
    assert main(["tune", "--config", str(bad), "--out", str(tmp_path / "x.yaml"), "--quiet"]) == 2
    assert "missing required key" in capsys.readouterr().err
