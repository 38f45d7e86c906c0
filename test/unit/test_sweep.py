"""`uav-formation sweep`: bad specs refused in one line, the table against direct engine runs,
resuming from the cache, the same table on a Dask cluster, and the shared executor.

The studies fly the paper scenario cut to 1 s (100 steps, about 0.05 s a run), 4 runs each.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from conftest import CONFIG, PAPER
from uav_sim.analysis.metrics import METRIC_KEYS, score_trajectory
from uav_sim.cli import main
from uav_sim.config.variants import load_variant
from uav_sim.engine.inproc import run
from uav_sim.study.executor import Rollouts
from uav_sim.study.plan import plan
from uav_sim.study.spec import load_spec
from uav_sim.study.table import CACHE, PARQUET

KAPPAS = (2, 5)
VARIANTS = ("ref_pd", "proposed")
SPEC = f"""
name: tiny
base: {PAPER}
variants: [{", ".join(VARIANTS)}]
set: {{duration: 1.0}}
grid: {{consensus.kappa: [{", ".join(map(str, KAPPAS))}]}}
"""


def write_spec(folder: Path, text: str, name: str = "study.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def sweep_cli(spec: Path, out: Path, capsys, *extra: str) -> tuple[int, str, str]:
    code = main(["sweep", str(spec), "--out", str(out), "--quiet", *extra])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def run_now(stdout: str) -> int:
    """How many runs the sweep says it ran (not from the cache): '4 runs (N run now on ...'."""
    return int(stdout.split("(", 1)[1].split(" run now", 1)[0])


@pytest.fixture(scope="module")
def local_study(tmp_path_factory) -> tuple[Path, Path, pd.DataFrame]:
    """The tiny study swept once on two local worker processes: (spec, out folder, table)."""
    folder = tmp_path_factory.mktemp("study")
    spec = write_spec(folder, SPEC)
    out = folder / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--quiet", "--workers", "2"]) == 0
    return spec, out, pd.read_parquet(out / PARQUET)


BAD_SPECS = [
    ("colour: red\n", "colour: unknown key"),
    ("grid: {consensus.kapa: [2, 5]}\n", "consensus.kapa: unknown key"),
    ("grid: {}\n", "grid: is empty"),
    ("grid: {consensus.kappa: 5}\n", "expected a non-empty list of values"),
    ("grid: {consensus.kappa: [2, abc]}\n", "expected a number, got 'abc' (variant ref_pd, consensus.kappa=abc)"),
    ("grid: {consensus.kappa: [2, 150]}\n", "kappa * dt = 1.5 must be < 1"),
    ("seeds: [1, 2]\n", "seeds: a scenario file has nothing random"),
    ("variants: [ref_pd, fancy]\n", "variants: expected a non-empty list"),
    ("sample: {count: 3, keys: {consensus.kappa: {low: 5, high: 2}}}\n", "low (5) must be below high (2)"),
    ("grid: {consensus.kappa: [2]}\nsample: {count: 2, keys: {consensus.kappa: {low: 1, high: 2}}}\n",
     "grid or sample, not both"),
    ("grid: {duration: [1.0, 2.0]}\n", "duration: is swept and fixed"),
    ("variants: ref_pd\n", "variants: expected a non-empty list"),
]


@pytest.mark.parametrize("body,message", BAD_SPECS, ids=[m for _, m in BAD_SPECS])
def test_a_bad_spec_exits_2_with_one_line_and_runs_nothing(tmp_path, capsys, body, message):
    spec = write_spec(tmp_path, f"base: {PAPER}\nset: {{duration: 1.0}}\n{body}")
    code, out, err = sweep_cli(spec, tmp_path / "out", capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("uav-formation: error: ") and message in err, err
    assert out == "" and not (tmp_path / "out").exists()


@pytest.mark.parametrize("text,message", [
    ("grid: {consensus.kappa: [2]}\n", "give exactly one of base, generate, draw"),
    ("generate: {n: 4, graph: tree}\nseeds: [1, 2]\n", "graph tree has nothing random"),
    ("base: missing.yaml\n", "base: no such file"),
    ("base: [unclosed\n", "invalid YAML"),
])
def test_a_bad_scenario_source_exits_2(tmp_path, capsys, text, message):
    code, _, err = sweep_cli(write_spec(tmp_path, text), tmp_path / "out", capsys)
    assert code == 2 and err.count("\n") == 1 and message in err, err


def test_bad_options_exit_2(tmp_path, capsys):
    spec = write_spec(tmp_path, SPEC)
    for extra, message in ((["--workers", "0"], "--workers: must be >= 1"),
                           (["--scheduler", "not an address"], "expected an address such as tcp://HOST:8786")):
        code, _, err = sweep_cli(spec, tmp_path / "out", capsys, *extra)
        assert code == 2 and err.count("\n") == 1 and message in err, err
    (tmp_path / "afile").write_text("x")
    code, _, err = sweep_cli(spec, tmp_path / "afile", capsys)
    assert code == 2 and "is a file" in err


def test_the_table_has_a_row_a_run_with_every_column(local_study):
    _, out, table = local_study
    assert len(table) == len(KAPPAS) * len(VARIANTS)
    for column in ("run_id", "scenario", "variant", "seed", "n_uavs", "consensus.kappa", "duration", *METRIC_KEYS,
                   "healthy", "health", "status", "error", "wall_s"):
        assert column in table.columns, column
    assert table["run_id"].is_unique and set(table["status"]) == {"ok"}
    assert [tuple(r) for r in table[["consensus.kappa", "variant"]].to_numpy()] == \
        [(k, v) for k in KAPPAS for v in VARIANTS]  # the spec's order
    csv = pd.read_csv(out / "runs.csv")
    assert list(csv.columns) == list(table.columns) and len(csv) == len(table)
    assert (out / "study.md").read_text().startswith("# Study: tiny")
    assert sorted(p.name for p in (out / "figures").glob("*.png")) == ["consensus.kappa.png"]


def test_every_metric_equals_a_direct_engine_run(local_study):
    """A row is `uav-formation run --variant V --set duration=1.0 --set consensus.kappa=K`."""
    _, _, table = local_study
    for _, row in table.iterrows():
        s, _ = load_variant(PAPER, row["variant"], ["duration=1.0", f"consensus.kappa={row['consensus.kappa']}"])
        traj = run(s, row["variant"])
        metrics = score_trajectory(traj)
        for key in METRIC_KEYS:
            assert row[key] == metrics[key], (row["variant"], row["consensus.kappa"], key)
        assert bool(row["healthy"]) == traj.health.healthy


def test_run_ids_are_stable_hashes_of_the_parameters(local_study, tmp_path):
    spec, _, table = local_study
    assert [t.run_id for t in plan(load_spec(spec))] == list(table["run_id"])
    other = plan(load_spec(write_spec(tmp_path, SPEC.replace("duration: 1.0", "duration: 2.0"))))
    assert not {t.run_id for t in other} & set(table["run_id"])


def test_resume_runs_nothing_again_then_only_the_deleted_runs(local_study, tmp_path, capsys):
    spec, first, table = local_study
    out = tmp_path / "out"
    shutil.copytree(first, out)
    cache_lines = (out / CACHE).read_text().splitlines()
    code, stdout, _ = sweep_cli(spec, out, capsys)
    assert code == 0 and run_now(stdout) == 0, stdout
    assert (out / CACHE).read_text().splitlines() == cache_lines  # nothing appended
    pd.testing.assert_frame_equal(pd.read_parquet(out / PARQUET), table)  # the same table, wall times too

    gone = {json.loads(line)["run_id"] for line in cache_lines[1:3]}
    (out / CACHE).write_text("\n".join([cache_lines[0], *cache_lines[3:]]) + "\n" + cache_lines[1][:20])  # + a cut line
    code, stdout, _ = sweep_cli(spec, out, capsys)
    assert code == 0 and run_now(stdout) == 2, stdout
    rerun = [json.loads(line)["run_id"] for line in (out / CACHE).read_text().splitlines()[len(cache_lines) - 2:]
             if line.endswith("}")]
    assert set(rerun) == gone
    again = pd.read_parquet(out / PARQUET)
    pd.testing.assert_frame_equal(again.drop(columns="wall_s"), table.drop(columns="wall_s"))


def test_the_table_alone_seeds_the_cache(local_study, tmp_path, capsys):
    spec, first, table = local_study
    out = tmp_path / "out"
    shutil.copytree(first, out)
    (out / CACHE).unlink()
    code, stdout, _ = sweep_cli(spec, out, capsys)
    assert code == 0 and run_now(stdout) == 0, stdout
    pd.testing.assert_frame_equal(pd.read_parquet(out / PARQUET), table)


@pytest.fixture
def dask_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        yield cluster
    finally:
        cluster.close()


@pytest.mark.slow  # a cluster of two worker processes: about 20 s
def test_a_dask_cluster_gives_the_same_table(local_study, dask_cluster, tmp_path, capsys):
    spec, _, table = local_study
    code, stdout, err = sweep_cli(spec, tmp_path / "dask", capsys, "--scheduler", dask_cluster.scheduler_address)
    assert code == 0, err
    assert run_now(stdout) == len(table) and "Dask scheduler" in stdout
    on_dask = pd.read_parquet(tmp_path / "dask" / PARQUET)
    pd.testing.assert_frame_equal(on_dask.drop(columns="wall_s"), table.drop(columns="wall_s"))


def test_seeds_make_generated_scenarios_and_a_sample_is_reproducible(tmp_path):
    text = ("generate: {n: 4, shape: circle, graph: random}\nseeds: [1, 2]\nset: {duration: 1.0}\n"
            "sample: {count: 3, seed: 7, keys: {consensus.kappa: {low: 1, high: 20, log: true}}}\n")
    tasks = plan(load_spec(write_spec(tmp_path, text)))
    assert len(tasks) == 2 * 3 and [t.columns["seed"] for t in tasks] == [1, 1, 1, 2, 2, 2]
    one, other = tasks[0].scenario.graph, tasks[3].scenario.graph  # another seed, another random graph
    assert (one.adjacency != other.adjacency).any() or (one.leader_links != other.leader_links).any()
    kappas = [t.columns["consensus.kappa"] for t in tasks]
    assert kappas[:3] == kappas[3:] and all(1 <= k <= 20 for k in kappas) and len(set(kappas)) == 3
    assert [t.run_id for t in plan(load_spec(write_spec(tmp_path, text, "again.yaml")))] == \
        [t.run_id for t in tasks]


@pytest.mark.parametrize("path", sorted((CONFIG / "studies").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_study_spec_plans(path):
    """The specs of config/studies load and every run of them parses (nothing flown)."""
    spec = load_spec(path)
    tasks = plan(spec)
    assert len(tasks) == spec.runs and len({t.run_id for t in tasks}) == len(tasks)


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x


@pytest.mark.parametrize("workers", [1, 2])
def test_the_executor_keeps_order_in_map_and_reports_errors(workers):
    ticks = []

    class Bar:
        def update(self, n: int = 1) -> None:
            ticks.append(n)

    with Rollouts(_square, workers, progress=Bar()) as pool:
        assert pool.map(list(range(7))) == [x * x for x in range(7)]
    assert sum(ticks) == 7
    with Rollouts(_fail_on_three, workers) as pool:
        got = dict(pool.unordered([1, 2, 3, 4], on_error=lambda item, exc: f"lost {item}: {exc}"))
    assert got == {0: 1, 1: 2, 2: "lost 3: three", 3: 4}
