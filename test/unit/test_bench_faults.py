"""benchmarks/faults.py: the worst case of a row's runs and the target's verdict, from fabricated run
records; the README's fault table is the one of the results file."""

from __future__ import annotations

import json
import sys

from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import faults  # noqa: E402

FLOOR = 0.2


def run(exit: int | None = 0, healthy: bool = True, j: float = 2.3, sep: float = 0.77, health: str = "") -> dict:
    return {"exit": exit, "healthy": healthy, "health": health, "J_total": j, "min_separation_m": sep, "wall_s": 18.0}


def test_the_worst_of_the_runs_is_reported_not_the_last_or_the_range():
    runs = [run(j=3.5, sep=0.67), run(j=147.0, sep=0.31), run(j=51.0, sep=0.23), run(j=2.1, sep=0.78)]
    w = faults.worst_case(runs, FLOOR)
    assert (w["worst_J_total"], w["worst_min_separation_m"]) == (147.0, 0.23)
    assert (w["runs"], w["exit_0"], w["healthy"], w["failed"], w["below_floor"]) == (4, 4, 4, 0, 0)
    assert w["target"] == "yes" and w["first_unhealthy"] == ""


def test_a_run_below_the_floor_that_exits_1_with_its_reason_is_the_accepted_fallback():
    reason = "uav_1 and uav_2 0.027 m apart < 0.2 m (separation floor) at t = 6.43 s"
    runs = [run(), run(exit=1, healthy=False, sep=0.027, j=234.0, health=reason), run(sep=0.199 + 0.002)]
    w = faults.worst_case(runs, FLOOR)
    assert w["target"] == "exits 1" and w["first_unhealthy"] == reason
    assert (w["exit_0"], w["healthy"], w["below_floor"], w["worst_min_separation_m"]) == (2, 2, 1, 0.027)
    both = faults.worst_case([run(exit=1, healthy=False, sep=0.1, health=f"formation error 30 m > 20 m; {reason}")],
                             FLOOR)
    assert both["first_unhealthy"] == f"{reason}; formation error 30 m > 20 m"  # the separation first


def test_a_silent_breach_a_silent_unhealthy_run_or_a_run_without_a_record_misses_the_target():
    assert faults.worst_case([run(), run(sep=0.199)], FLOOR)["target"] == "no"  # exit 0, healthy, too close
    assert faults.worst_case([run(), run(healthy=False, health="x")], FLOOR)["target"] == "no"  # unhealthy, exit 0
    assert faults.worst_case([run(exit=1, healthy=False, health="")], FLOOR)["target"] == "no"  # no reason
    lost = [run(j=9.0, sep=0.5), {"exit": 1, "wall_s": 3.0, "error": "mission failed: the clock stalled"}]
    w = faults.worst_case(lost, FLOOR)
    assert w["target"] == "no" and w["failed"] == 1 and w["first_unhealthy"] == "mission failed: the clock stalled"
    assert (w["worst_J_total"], w["worst_min_separation_m"]) == (9.0, 0.5)  # from the runs that were scored
    assert faults.worst_case([{"exit": None, "wall_s": 600.0, "error": "timed out"}], FLOOR)["worst_J_total"] is None


def test_the_tables_and_the_json_record_of_every_run():
    rows = [{"fault": "no fault", "mode": "lockstep", "runs": [run()]},
            {"fault": "uav_1 paused 1 s", "mode": "realtime",
             "runs": [run(j=51.0, sep=0.25), run(exit=1, healthy=False, sep=0.03, j=147.0, health="a | b " * 30)]}]
    for r in rows:
        r["worst"] = faults.worst_case(r["runs"], FLOOR)
    table = faults.worst_table(rows, FLOOR)
    lines = table.splitlines()
    assert lines[0] == faults.BEGIN and lines[-1] == faults.END
    assert "| no fault | lockstep | 1 | 1 | 1 | 2.3 | 0.77 | yes | - |" in lines
    paused = next(line for line in lines if line.startswith("| uav_1 paused"))
    assert "| 2 | 1 | 1 | 147 | 0.03 | exits 1 with the reason | a / b" in paused and paused.endswith("... |")
    assert paused.count("|") == 10  # the reason's own bars are escaped
    text = faults.report(rows, FLOOR, "python benchmarks/faults.py --repeat 2")
    assert faults.table_of(text) == table and "0.25-0.77" not in text and "0.03-0.25" in text  # ranges: realtime
    json.dumps(rows)  # the companion file takes the rows as they are
    readme = f"# x\n\nbefore\n{faults.BEGIN}\nold\n{faults.END}\nafter\n"
    assert faults.splice(readme, table) == f"# x\n\nbefore\n{table}\nafter\n"


def test_the_readme_carries_the_fault_table_of_the_results_file():
    results = faults.table_of((ROOT / "benchmarks" / "results" / "faults.md").read_text())
    readme = (ROOT / "README.md").read_text()
    assert results and faults.table_of(readme) == results
    assert "benchmarks/results/faults.md" in readme and len(readme.splitlines()) < 200
    docs = (ROOT / "docs" / "faults.md").read_text()
    assert "../benchmarks/results/faults.md" in docs and "--repeat 5" in docs
    assert "--repeat 5" in (ROOT / "Makefile").read_text().split("bench-faults:")[1].split("\n\n")[0]
