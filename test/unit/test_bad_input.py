"""Every bad scenario gives exit code 2 and one line naming the file, the key and the problem."""

from __future__ import annotations

import copy

import pytest

from conftest import run_cli, run_cli_process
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
    ("mission too long", "duration", 1.0e12, "duration", "at most 1,000,000"),
    ("dt too small", "dt", 1.0e-12, "duration", "at most 1,000,000"),
]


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


@pytest.mark.slow
def test_console_script_gives_no_traceback(tmp_path, paper_yaml, write_scenario):
    cfg = write_scenario(mutate(paper_yaml, "graph.edges", [[1, 1]]))
    proc = run_cli_process(["run", "--config", cfg], timeout=120)
    assert proc.code == 2
    assert "Traceback" not in proc.err
    assert proc.err.count("\n") == 1 and "self-loop on UAV 1" in proc.err


def test_a_mission_the_machine_cannot_hold_is_refused_before_it_starts():
    from uav_sim.config.scenario import ConfigError
    from uav_sim.ros.launch.orchestrator import WORKER_MEMORY_MB, check_capacity

    check_capacity(9, available_mb=24_000, max_processes=100_000)  # the paper graph here: fine
    with pytest.raises(ConfigError, match="need about .* MB.*--nodes-per-process"):
        check_capacity(200, available_mb=200 * WORKER_MEMORY_MB)
    with pytest.raises(ConfigError, match="process limit"):
        check_capacity(60, available_mb=1e9, max_processes=64)


def test_a_file_that_is_not_utf8_is_refused(tmp_path, capsys):
    cfg = tmp_path / "binary.yaml"
    cfg.write_bytes(b"\xff\xfe\x00name")
    code, _, err = run_cli(["run", "--config", str(cfg)], capsys)
    assert code == 2 and "not UTF-8" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, message", [
    (["run", "--config", "x.yaml", "--variant", "bogus"], "invalid choice: 'bogus'"),
    (["scenario", "new", "--n", "abc", "--out", "s.yaml"], "invalid int value: 'abc'"),
    (["topic", "hz"], "required: topic"),
    ([], "required: command"),
])
def test_argument_errors_take_one_line(args, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(args)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and message in err and len(err.strip().splitlines()) == 1, err


def test_output_paths_that_cannot_be_written_are_refused_before_any_work(tmp_path, capsys, monkeypatch):
    """A file where a folder must be, or a folder where a file must be: one line, exit 2, and
    tune says so before its rollouts (they would be lost), not after."""
    from conftest import CONFIG

    line3 = str(CONFIG / "examples" / "line3.yaml")
    afile = tmp_path / "afile"
    afile.write_text("mine")
    import uav_sim.tuning.search

    monkeypatch.setattr(uav_sim.tuning.search, "tune", lambda *a, **k: pytest.fail("tuned before checking --out"))
    tune = ["tune", "--config", line3, "--optimizer", "random", "--budget", "2", "--pop-size", "2"]
    for args, message in (([*tune, "--out", str(tmp_path)], "is a directory"),
                          ([*tune, "--out", str(afile / "x.yaml")], "is a file"),
                          ([*tune, "--seed", "-1", "--out", str(tmp_path / "t.yaml")], "--seed: must be >= 0"),
                          (["scenario", "new", "--n", "3", "--out", str(tmp_path), "--overwrite"], "is a directory"),
                          (["scenario", "new", "--n", "3", "--out", str(afile / "x.yaml")], "is a file")):
        code, _, err = run_cli(args, capsys)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, (args, err)
    assert afile.read_text() == "mine" and not list(tmp_path.glob("*.tmp"))


def test_a_run_directory_with_a_bad_run_json_is_refused(tmp_path, capsys):
    for content in ("[]", "{}", '{"domain": "abc"}', '{"domain": 999}', '{"domain": -3}'):
        (tmp_path / "run.json").write_text(content)
        code, _, err = run_cli(["topic", "list", "--run", str(tmp_path)], capsys)
        assert code == 2 and "0..232" in err and len(err.strip().splitlines()) == 1, (content, err)


def test_bag_recover_leaves_a_directory_without_a_readable_message_as_it_was(tmp_path, capsys):
    (tmp_path / "x_0.mcap").write_bytes(bytes(range(256)) * 20)
    (tmp_path / "metadata.yaml").write_text("mine: 1\n")
    code, _, err = run_cli(["bag", "recover", str(tmp_path)], capsys)
    assert code == 2 and "nothing changed" in err and len(err.strip().splitlines()) == 1, err
    assert (tmp_path / "metadata.yaml").read_text() == "mine: 1\n"
    assert (tmp_path / "x_0.mcap").read_bytes() == bytes(range(256)) * 20


def test_a_key_given_twice_is_refused(tmp_path, capsys):
    from conftest import CONFIG

    cfg = tmp_path / "twice.yaml"
    cfg.write_text((CONFIG / "examples" / "line3.yaml").read_text() + "dt: 0.02\n")
    code, _, err = run_cli(["run", "--config", str(cfg)], capsys)
    assert code == 2 and "key 'dt' given twice" in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("flag", [["--fault", "kill:uav_1@1"], ["--loss", "10"], ["--delay", "5"], ["--respawn"]])
def test_graph_options_are_refused_in_process(flag, capsys):
    from conftest import CONFIG

    code, out, err = run_cli(["run", "--config", str(CONFIG / "examples" / "line3.yaml"), *flag], capsys)
    assert code == 2 and out == "" and f"{flag[0]}: acts on the ROS 2 node graph" in err, err
