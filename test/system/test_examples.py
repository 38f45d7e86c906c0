"""The scripts in examples/ run as a user runs them, and print what the API says of their missions;
a mission a script started stops when asked to."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time

import pytest

from conftest import LINE3, PAPER, ROOT, alive
from uav_sim.app import MissionOptions, MissionStopped, RunRecord, start
from uav_sim.app.inproc import run_inproc
from uav_sim.config.variants import VARIANTS

EXAMPLES = ROOT / "examples"


def run_example(name: str, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-1500:]
    return proc


@pytest.mark.slow
def test_compare_variants_prints_every_variant_as_the_engine_flies_it():
    out = run_example("compare_variants.py", "--set", "duration=4.0").stdout.splitlines()
    assert out[0] == "paper-line6: 6 UAVs, 400 steps, in process"
    rows = {line.split()[0]: line.split()[1:] for line in out[2:-1]}
    assert list(rows) == list(VARIANTS)
    want = {v: run_inproc(str(PAPER), v, ["duration=4.0"], None) for v in VARIANTS}
    for v in VARIANTS:
        assert rows[v][0] == f"{want[v]['J_total']:.4g}" and rows[v][-1] == str(want[v]["healthy"]), v
    change = 100.0 * (want["proposed"]["J_total"] / want["ref_pd"]["J_total"] - 1.0)
    assert out[-1] == f"proposed against ref_pd: J_total {change:+.1f} %" and change < 0


@pytest.mark.slow
def test_kill_and_respawn_flies_both_missions_at_once_on_their_own_domains(no_strays):
    runs = no_strays.parent / "runs"
    out = run_example("kill_and_respawn.py", "--config", str(LINE3), "--uav", "uav_3", "--at", "0.5",
                      "--after", "0.5", "--runs", str(runs), "--without").stdout
    lines = out.splitlines()
    assert lines[0] == "kill uav_3 at 0.5 s, respawn 0.5 s later (lockstep)"
    assert "  respawned uav_3: state from step 49, rejoined at step 100, final task error " in out
    printed = {m["name"]: m for m in re.finditer(
        r"^(?P<name>with(out)? respawn): J_total (?P<j>\S+), .* dropped (?P<dropped>\{.*\}), recorded "
        r"(?P<pct>\S+) %, healthy (?P<healthy>\w+) \(domain (?P<domain>\d+)\)$", out, re.M)}
    assert set(printed) == {"with respawn", "without respawn"}, out
    assert printed["with respawn"]["domain"] != printed["without respawn"]["domain"]
    for name, folder in (("with respawn", "respawn"), ("without respawn", "no-respawn")):
        record = RunRecord.load(runs / "kill-uav_3" / f"{folder}.run")
        assert printed[name]["j"] == f"{record.metrics['J_total']:.4g}"
        assert str(record.domain) == printed[name]["domain"] and record.dropped == {"uav_3": 50}
        assert record.recorded_pct == 100.0 and record.scored_uavs == 2
    assert RunRecord.load(runs / "kill-uav_3" / "no-respawn.run").respawned is None


def test_a_started_graph_mission_stops_on_request(no_strays):
    """stop() ends every process of a mission still starting up; wait() then says it was stopped."""
    mission = start(MissionOptions(LINE3, mode="lockstep", bag=no_strays))
    deadline = time.monotonic() + 120
    while not (mission.run_dir / "run.json").exists():
        assert time.monotonic() < deadline and not mission.done(), "the mission never wrote its run.json"
        time.sleep(0.1)
    pids = json.loads((mission.run_dir / "run.json").read_text())["pids"].values()
    mission.stop()
    assert mission.done()
    with pytest.raises(MissionStopped):
        mission.wait()
    assert not [p for p in pids if alive(p)]
