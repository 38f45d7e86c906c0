"""Offline analysis of bags: tidy tables, `score`, `report`, the notebook, bad bags."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import matplotlib.image as mpimg
import pytest

from conftest import LINE3, ROOT, reaped, run_cli
from uav_sim.analysis.frames import load_bag
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc
from uav_sim.cli import main

pytestmark = pytest.mark.slow  # every test reads the module's two graph runs


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    """Two lockstep runs of the 3-UAV mission (ref_pd and no_ref), made once for the module."""
    runs = tmp_path_factory.mktemp("runs")
    out = {}
    with reaped(runs):
        for variant in ("ref_pd", "no_ref"):
            bag = runs / "line3" / f"{variant}-lockstep"
            assert main(["run", "--mode", "lockstep", "--config", str(LINE3), "--variant", variant, "--bag",
                         str(bag), "--json"]) == 0
            out[variant] = bag
    return out


def test_tables_are_tidy(bags):
    f = load_bag(bags["ref_pd"])
    n, k1 = f.scenario.n, f.scenario.steps + 1
    assert len(f.uavs) == n * k1 and set(f.uavs["uav"]) == {1, 2, 3}
    for col in ("t", "x", "y", "z", "vx", "phi", "x_d", "error", "xi_alpha", "d_max_y"):
        assert col in f.uavs.columns and f.uavs[col].notna().all()
    assert len(f.leader) == k1 and {"xi_r_x", "xi_c_alpha", "c_a_z", "qp_status"} <= set(f.leader.columns)
    assert len(f.accel) == (k1 - 1) * 8 * 3 and set(f.accel["axis"]) == {"x", "y", "z"}
    assert (f.accel["a_neg"] < f.accel["a_pos"]).all()


def test_score_of_a_bag_equals_the_run(bags, capsys):
    scored = json.loads(run_cli(["score", bags["ref_pd"], "--json"], capsys).ok().out)  # one object, nothing more
    result = json.loads((bags["ref_pd"].with_name("ref_pd-lockstep.run") / "result.json").read_text())
    inproc = run_inproc(str(LINE3), "ref_pd", [], None)
    for key in METRIC_KEYS:
        assert scored[key] == result[key], key  # identical to what the run printed
        assert scored[key] == pytest.approx(inproc[key], abs=1e-9), key  # and to the engine


def test_report_writes_every_figure(bags, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", str(bags["no_ref"]), str(bags["ref_pd"]), "--out", str(out)]) == 0
    expected = {"formation_no_ref.png", "formation_ref_pd.png", "formation_error.png", "adjacent_distances.png",
                "extreme_accel.png", "correction.png", "reference.png", "cost.png"}
    assert {p.name for p in out.glob("*.png")} == expected
    sizes = {}
    for name in expected:
        img = mpimg.imread(out / name)
        assert img.ndim == 3 and img.std() > 0.01, name  # not blank
        sizes[name] = img.shape[:2]
    assert sizes["formation_ref_pd.png"] == (550, 1320)  # 12 x 5 in at 110 dpi
    assert sizes["cost.png"] == (440, 715)
    md = (out / "report.md").read_text()
    for name in expected:
        assert f"]({name})" in md
    assert "| ref_pd |" in md and "| no_ref |" in md and "paper whole (s)" in md


def _run_notebook(runs: Path) -> str:
    """Execute the notebook on a folder of bags; its text output (it must raise nothing)."""
    import os

    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "notebooks" / "analyse_runs.ipynb", as_version=4)
    os.environ["UAV_RUNS"] = str(runs)
    try:
        NotebookClient(nb, timeout=300, kernel_name="python3",
                       resources={"metadata": {"path": str(ROOT / "notebooks")}}).execute()
    finally:
        del os.environ["UAV_RUNS"]
    assert not [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    return "".join(o.get("text", "") + str(o.get("data", {}).get("text/plain", "")) for o in outputs)


def test_notebook_runs_clean_and_compares_lockstep_with_realtime(bags, tmp_path):
    """The two lockstep bags, and ref_pd flown in realtime beside them: the notebook pairs the modes."""
    runs = tmp_path / "line3"
    runs.mkdir()
    for bag in bags.values():
        for path in (bag, bag.with_name(bag.name + ".run")):
            (runs / path.name).symlink_to(path, target_is_directory=True)
    with reaped(tmp_path):
        code = main(["run", "--mode", "realtime", "--config", str(LINE3), "--variant", "ref_pd", "--bag",
                     str(runs / "ref_pd-realtime"), "--json"])
    assert code in (0, 1)  # a starved machine flies it unhealthy: the bag is whole all the same
    out = _run_notebook(runs)
    assert "3 bags in" in out and "ref_pd (realtime)" in out and "variants flown in both modes: ref_pd" in out
    assert "ref_pd {'lockstep':" in out  # J_total of both modes
    assert "timing of 3 runs" in out and "latency p50 (ms)" in out  # the realtime run measured its latency


def test_notebook_on_an_empty_folder_says_so(tmp_path):
    out = _run_notebook(tmp_path)
    assert "0 bags in" in out and "No bags in" in out and "make demo" in out


def test_bad_bags_exit_2_without_traceback(bags, tmp_path, capsys):
    capsys.readouterr()
    assert main(["score", str(tmp_path / "missing")]) == 2
    assert "not a bag directory" in capsys.readouterr().err
    cut = tmp_path / "cut"
    shutil.copytree(bags["ref_pd"], cut)
    mcap = next(cut.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    for cmd in (["score", str(cut)], ["report", str(cut), "--out", str(tmp_path / "r")]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and str(cut) in err and "Traceback" not in err


def test_report_refuses_an_output_it_cannot_make(bags, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    for out, message in ((afile, "is a file; give a folder"), (afile / "inner", "is a file, so")):
        assert main(["report", str(bags["ref_pd"]), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert afile.read_text() == "mine"
    assert main(["topic", "list", "--run", str(afile)]) == 2  # a file, not a run directory
    assert "not a run directory" in capsys.readouterr().err
