"""analysis.run_timing: what a run measured of itself, read from the run directory beside its bag."""

from __future__ import annotations

import json

from uav_sim.analysis import run_timing


def test_timing_and_the_nodes_counts_come_from_the_run_directory(tmp_path):
    bag = tmp_path / "x"
    bag.mkdir()
    run = tmp_path / "x.run"
    run.mkdir()
    reports = [{"node": "uav_1", "rejected": {"/uav_2/consensus": 3}, "extra_publishers": {"/uav_2/consensus": 1}},
               {"node": "uav_2", "rejected": {"/uav_1/state": 2}, "extra_publishers": {}}]
    result = {"latency_p50_ms": 0.4, "latency_p99_ms": 2.5, "missed_periods_pct": 1.5, "startup_s": 3.0,
              "cpu_ms_per_step": {"uav_1": 0.5, "uav_2": 0.7}, "reports": reports}
    (run / "result.json").write_text(json.dumps(result))
    t = run_timing(bag)
    assert t["latency p99 (ms)"] == 2.5 and t["missed periods (%)"] == 1.5 and t["start-up (s)"] == 3.0
    assert t["max process CPU a step (ms)"] == 0.7
    assert t["rejected by the nodes"] == 5 and t["second publishers seen"] == ["/uav_2/consensus"]


def test_a_bag_without_a_readable_run_directory_has_no_timing(tmp_path):
    assert run_timing(tmp_path / "nowhere") == {}
    (tmp_path / "b.run").mkdir()
    (tmp_path / "b.run" / "result.json").write_text("[1, 2")
    assert run_timing(tmp_path / "b") == {}
