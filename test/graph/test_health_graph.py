"""Health monitoring over the ROS graph: the nodes' own checks, the record, and `score` of the bag."""

from __future__ import annotations

import json
import shutil

import pytest
import yaml

from conftest import PAPER, run_cli


@pytest.mark.slow
def test_a_lockstep_paper_run_is_healthy_and_its_bag_scores_alike(capsys, no_strays, tmp_path):
    """One short lockstep run: every UAV node and the virtual leader report their own health,
    the record joins them with the bag's, and `score` of the bag says the same; the same bag
    with tight bounds in its scenario is unhealthy for `score` (exit 1, one warning line naming
    the run by its bag, as no run.json lies beside the copy)."""
    record = run_cli(["run", "--mode", "lockstep", "--config", PAPER, "--variant", "ref_pd", "--bag", no_strays,
                      "--json", "--set", "duration=5.0"], capsys).ok().record
    assert record["healthy"] is True and record["health"] == "", record["health"]
    reports = json.loads((no_strays.with_name("bag.run") / "result.json").read_text())["reports"]
    mission = {r["node"]: r["health"] for r in reports if r["role"] in ("uav", "leader")}
    assert set(mission) == {*(f"uav_{i}" for i in range(1, 7)), "virtual_leader"}
    assert all(h == {"healthy": True, "reasons": []} for h in mission.values()), mission

    code, out, err = run_cli(["score", no_strays, "--json"], capsys)
    assert code == 0
    assert json.loads(out)["healthy"] is True and "warning" not in err

    tight = tmp_path / "tight"
    shutil.copytree(no_strays, tight)
    doc = yaml.safe_load((tight / "scenario.yaml").read_text())
    doc["health"] = {"max_error_m": 1e-4, "max_spread_m": None}
    (tight / "scenario.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    code, out, err = run_cli(["score", tight, "--json"], capsys)
    assert code == 1
    assert json.loads(out)["healthy"] is False
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uav-formation: warning: unhealthy run (tight): formation error")
    assert run_cli(["report", no_strays, tight, "--out", tmp_path / "report"], capsys).code == 0
    md = (tmp_path / "report" / "report.md").read_text()
    header = next(line for line in md.splitlines() if line.startswith("| variant |"))
    assert "healthy" in [c.strip() for c in header.split("|")]
    assert "- `ref_pd`: healthy" in md and "- `tight`: **unhealthy**: formation error" in md
