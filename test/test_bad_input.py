"""Every bad scenario gives exit code 2 and one line naming the file, the key and the problem."""

from __future__ import annotations

import copy
import subprocess
import sys

import pytest

from uav_sim.cli import main


def mutate(data: dict, path: str, value) -> dict:
    data = copy.deepcopy(data)
    keys = path.split(".")
    node = data
    for k in keys[:-1]:
        node = node[k]
    if value is DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


DELETE = object()

CASES = [
    ("missing key", "duration", DELETE, "duration", "missing required key"),
    ("unknown key", "colour", "red", "colour", "unknown key"),
    ("unknown nested key", "graph.weights", [1], "graph.weights", "unknown key"),
    ("wrong shape", "formation", [[0, 1], [0, 2, 0]], "formation[0]", "list of 3 numbers"),
    ("wrong start shape", "reference.start", [0, 0, 0], "reference.start", "list of 6 numbers"),
    ("non-finite", "dt", float("nan"), "dt", "finite"),
    ("non-finite in list", "formation", [[0, 2.0, 0], [0, float("inf"), 0]], "formation[1][1]", "finite"),
    ("dt zero", "dt", 0.0, "dt", "> 0"),
    ("dt negative", "dt", -0.01, "dt", "> 0"),
    ("self-loop", "graph.edges", [[1, 1]], "graph.edges[0]", "self-loop"),
    ("id out of range", "graph.edges", [[1, 7]], "graph.edges[0]", "out of range 1..6"),
    ("leader id out of range", "graph.leader", [0], "graph.leader[0]", "out of range"),
    ("unreachable", "graph.edges", [[1, 2], [1, 3], [4, 5]], "graph", "no path to the virtual leader"),
    ("unknown preset", "vehicle", "hummingbird", "vehicle", "unknown vehicle preset 'hummingbird'"),
    ("bad variant option", "reference_ctrl", {"extreme_points": "hull"}, "reference_ctrl.extreme_points",
     "unknown value 'hull'"),
    ("bad law", "consensus", {"law": "gossip"}, "consensus.law", "unknown value"),
    ("weak vehicle", "vehicle", {"preset": "drones2024", "f_max": 5.35}, "vehicle.f_max", "cannot lift"),
    ("segment backwards", "reference.accel", [[2, 1, [0, 0, 0, 0, 0, 0]]], "reference.accel[0]", "after"),
    ("string number", "duration", "twelve", "duration", "expected a number"),
    ("name leaves the run folder", "name", "../../outside", "name", "it names the run folder"),
    ("name with a slash", "name", "a/b", "name", "it names the run folder"),
]


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("label,path,value,key,problem", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_exits_2_with_one_line(label, path, value, key, problem, paper_yaml, write_scenario,
                                            capsys):
    cfg = write_scenario(mutate(paper_yaml, path, value))
    code, out, err = run_cli(["run", "--config", str(cfg), "--variant", "ref_pd", "--json"], capsys)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(cfg) in lines[0] and f": {key}: " in lines[0] and problem in lines[0], lines[0]


def test_unreadable_and_malformed_files(tmp_path, capsys):
    missing = tmp_path / "nope.yaml"
    code, _, err = run_cli(["run", "--config", str(missing)], capsys)
    assert code == 2 and str(missing) in err and "cannot read file" in err and len(err.splitlines()) == 1
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nformation: [[0, 1, 0]\n")
    code, _, err = run_cli(["run", "--config", str(bad)], capsys)
    assert code == 2 and str(bad) in err and "invalid YAML at line" in err and len(err.splitlines()) == 1
    listy = tmp_path / "list.yaml"
    listy.write_text("- 1\n- 2\n")
    code, _, err = run_cli(["run", "--config", str(listy)], capsys)
    assert code == 2 and "mapping" in err


def test_bad_overrides(capsys):
    from conftest import CONFIG
    cfg = str(CONFIG / "paper.yaml")
    code, _, err = run_cli(["run", "--config", cfg, "--set", "consensus.kappa"], capsys)
    assert code == 2 and "key.path=value" in err
    code, _, err = run_cli(["run", "--config", cfg, "--set", "consensus.kappa=-1"], capsys)
    assert code == 2 and "consensus.kappa: must be > 0" in err
    code, _, err = run_cli(["run", "--config", cfg, "--variant", "proposed", "--tuned", "/no/such.yaml"], capsys)
    assert code == 2 and "/no/such.yaml" in err


def test_console_script_gives_no_traceback(tmp_path, paper_yaml, write_scenario):
    cfg = write_scenario(mutate(paper_yaml, "graph.edges", [[1, 1]]))
    proc = subprocess.run([sys.executable, "-m", "uav_sim.cli", "run", "--config", str(cfg)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and "self-loop on UAV 1" in proc.stderr


def test_a_mission_the_machine_cannot_hold_is_refused_before_it_starts():
    from uav_sim.ros.orchestrator import WORKER_MEMORY_MB, check_capacity
    from uav_sim.scenario import ConfigError

    check_capacity(9, available_mb=24_000, max_processes=100_000)  # the paper graph here: fine
    with pytest.raises(ConfigError, match="need about .* MB.*--nodes-per-process"):
        check_capacity(200, available_mb=200 * WORKER_MEMORY_MB)
    with pytest.raises(ConfigError, match="process limit"):
        check_capacity(60, available_mb=1e9, max_processes=64)
