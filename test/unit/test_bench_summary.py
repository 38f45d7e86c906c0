"""benchmarks/summary.py: each target judged from the figures of scale.json and qp_solvers.json,
and the CPU bound of the one-process-per-UAV layout worked out from its measured CPU."""

from __future__ import annotations

import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import summary  # noqa: E402

SCALE = {"lockstep": {"6/1": {"rtf": 3.0, "ms_per_step": 10 / 3.0, "floor_ratio": 9.0, "cpu_ms_per_step": 6.0},
                      "6/all": {"rtf": 20.0, "ms_per_step": 0.5, "floor_ratio": 1.2},
                      "48/all": {"rtf": 0.9}, "48/8": {"rtf": 0.2}},
         "realtime": {"24/events/all": {"missed_pct": 0.5, "latency_p99_ms": 0.3},
                      "24/events/1": {"failed": "timed out"}},
         "engine_rtf": {"96": 70.0}, "recorder": {"48/all": {"recorded_pct": 99.5}}}


def verdicts() -> dict[str, str]:
    rows = summary.target_rows(SCALE, {"osqp_p99_us": 250.0})
    return {r.split(" | ")[0].lstrip("| "): r.rsplit(" | ", 1)[1].rstrip(" |") for r in rows}


def test_each_target_is_judged_from_its_figure():
    met = verdicts()
    assert met["lockstep N = 6, every node in one process (the default)"] == "yes"
    assert met["lockstep N = 6, one process per UAV"] == "**no**"
    assert met["lockstep N = 6 per step / ping-pong floor, every node in one process (the default)"] == "yes"
    assert met["lockstep N = 48, nodes packed (all per process, the best)"] == "**no**"  # 0.9x, the best of two
    assert met["realtime 100 Hz N = 24, missed periods (events, all per process; median run)"] == "yes"
    assert met["realtime 100 Hz N = 24, missed periods (events, 1 per process; median run)"] == "**no**"  # failed
    assert met["QP p99 per solve, default solver (OSQP)"] == "**no**"
    assert met["in-process engine N = 96"] == "yes"
    assert met["recorder at N = 48, 100 Hz (all per process): recorded"] == "**no**"


def test_the_cpu_bound_of_one_process_per_uav():
    (note,) = [line for line in summary.cpu_bound_note(SCALE, 2) if line]
    # 6 ms of CPU a step on 2 cores: at least 3 ms a step, at most 3.3x of a 10 ms step
    assert "at least 3.00 ms, at most 3.3x real time (measured 3.00x)" in note
    assert "at most 2.0 ms of CPU a step" in note
    assert summary.cpu_bound_note({"lockstep": {}}, 2) == []
