"""Hostile files and options: each is refused in one line with exit code 2, after bounded work."""

from __future__ import annotations

import copy
import tracemalloc

import pytest
import yaml

from conftest import CONFIG, LINE3, run_cli


def one_line_exit_2(run) -> str:
    """The error of a refused command: exit 2, one line on stderr, no traceback."""
    assert run.code == 2, run.err[-1500:]
    lines = run.err.strip().splitlines()
    assert len(lines) == 1, run.err[-1500:]
    assert "Traceback" not in run.err
    return lines[0]


def alias_bomb(levels: int = 9, width: int = 9) -> str:
    """A short scenario whose `name` expands to width**levels strings through nested anchors."""
    rows = ['a0: &a0 ["xxxxxxxx"' + ', "xxxxxxxx"' * (width - 1) + "]"]
    for k in range(1, levels):
        rows.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]")
    return "\n".join(rows) + f"\nname: *a{levels - 1}\n"


def test_alias_bomb_refused_before_expanding(tmp_path, capsys, monkeypatch):
    from uav_sim.config import reader

    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb())
    composed = []
    original = reader.LimitedLoader.compose_node

    def counting(self, parent, index):
        composed.append(1)
        return original(self, parent, index)

    monkeypatch.setattr(reader.LimitedLoader, "compose_node", counting)
    tracemalloc.start()
    try:
        line = one_line_exit_2(run_cli(["check", path], capsys))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert "alias" in line and str(path) in line
    assert len(composed) < 1000  # the file's own nodes, not their 9**9 expansion
    assert peak < 50e6


def test_deep_nesting_exits_2(tmp_path, capsys):
    path = tmp_path / "deep.yaml"
    path.write_text("name: " + "[" * 5000 + "]" * 5000 + "\n")
    line = one_line_exit_2(run_cli(["check", path], capsys))
    assert "nested deeper than" in line


def test_large_file_refused(tmp_path, capsys):
    path = tmp_path / "big.yaml"
    path.write_text("name: x\n" + "# padding\n" * 200_000)
    line = one_line_exit_2(run_cli(["check", path], capsys))
    assert "larger than" in line


def test_quoted_values_are_truncated(paper_yaml, write_scenario, capsys):
    data = copy.deepcopy(paper_yaml)
    data["duration"] = "x" * 5_000
    data["graph"]["edges"][0] = list(range(2_000))
    line = one_line_exit_2(run_cli(["check", write_scenario(data)], capsys))
    assert len(line) < 400 and "..." in line


def test_unusable_bag_path_exits_2(capsys):
    line = one_line_exit_2(run_cli(["run", "--config", LINE3, "--mode", "lockstep", "--bag", "/proc/x"], capsys))
    assert "--bag" in line


def test_bag_with_inproc_refused(tmp_path, capsys):
    line = one_line_exit_2(run_cli(["run", "--config", LINE3, "--bag", tmp_path / "bag"], capsys))
    assert "--bag" in line and "inproc" in line


def test_cpu_estimate_refuses_a_mission_too_large(tmp_path, capsys, monkeypatch):
    from uav_sim.app.checks import check
    from uav_sim.config.options import MissionOptions
    from uav_sim.ros.launch import layout

    monkeypatch.setattr(layout.os, "sched_getaffinity", lambda pid: {0, 1})  # two cores, as measured
    cfg = CONFIG / "examples" / "grid24.yaml"  # 24 UAVs, a process each, in realtime: 66 % periods missed
    args = ["run", "--config", cfg, "--mode", "realtime", "--nodes-per-process", 1, "--bag", tmp_path / "bag"]
    line = one_line_exit_2(run_cli(args, capsys))
    assert "--force" in line and "CPU" in line
    plan = check(MissionOptions(cfg, mode="realtime", nodes_per_process=1, bag=tmp_path / "bag", force=True))
    assert plan.scenario.n == 24 and not (tmp_path / "bag").exists()  # --force: checked, nothing started


def test_cpu_estimate_model():
    from uav_sim.ros.launch.layout import check_cpu, cpu_ms_per_step

    assert cpu_ms_per_step(6, 1) > cpu_ms_per_step(6, "all")
    check_cpu(6, 1, 9, mode="realtime", dt=0.01, duration=12.0, cores=2)  # the fault runs: fine
    check_cpu(48, 8, 9, mode="lockstep", dt=0.01, duration=12.6, cores=2)  # the scale benchmark's row
    from uav_sim.config.scenario import ConfigError

    with pytest.raises(ConfigError, match="realtime"):
        check_cpu(24, 1, 27, mode="realtime", dt=0.01, duration=12.0, cores=2)
    check_cpu(24, 1, 27, mode="realtime", dt=0.01, duration=12.0, cores=2, force=True)
    with pytest.raises(ConfigError, match="stepping"):  # the 200-UAV grid that ran past 120 s
        check_cpu(200, "all", 1, mode="lockstep", dt=0.01, duration=13.94, cores=2)


def test_unreachable_acceleration_refused(paper_yaml, write_scenario, capsys):
    data = copy.deepcopy(paper_yaml)
    data["reference"]["accel"][0][2] = [1e12, 0, 0, 0, 0, 0]
    line = one_line_exit_2(run_cli(["check", write_scenario(data)], capsys))
    assert "reference.accel[0][2]" in line and "f_max" in line


def test_overlapping_accelerations_add_up(paper_yaml, write_scenario, capsys):
    data = copy.deepcopy(paper_yaml)
    data["reference"]["accel"] = [[0, 2, [100, 0, 0, 0, 0, 0]]] * 3  # each within 10 f_max / mass, not together
    line = one_line_exit_2(run_cli(["check", write_scenario(data)], capsys))
    assert "together" in line and "f_max" in line


@pytest.mark.parametrize("dup", [[1, 2], [2, 1]])
def test_duplicate_edge_refused(dup, paper_yaml, write_scenario, capsys):
    data = copy.deepcopy(paper_yaml)
    first = data["graph"]["edges"][0]
    assert sorted(first) == [1, 2], first
    data["graph"]["edges"].append(dup)
    line = one_line_exit_2(run_cli(["check", write_scenario(data)], capsys))
    assert "graph" in line and "1-2" in line and "twice" in line


def test_graph_error_on_duplicate_edge():
    from uav_consensus.graph import FormationGraph, GraphError

    with pytest.raises(GraphError, match="twice"):
        FormationGraph.from_edges(3, [(0, 1), (1, 2), (1, 0)], [0])


def test_override_alias_bomb_refused(capsys):
    from uav_sim.config.overrides import parse_override
    from uav_sim.config.scenario import ConfigError

    text = alias_bomb().replace("\n", ", ").replace(": ", ": ")
    flow = "{" + text.rstrip(", ") + "}"
    yaml.safe_load(flow)  # valid YAML; PyYAML itself shares the nodes
    with pytest.raises(ConfigError, match="alias"):
        parse_override("name=" + flow)
