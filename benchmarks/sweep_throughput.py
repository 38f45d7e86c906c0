"""Sweep throughput against tune's rollouts, side by side on the same local workers (target: the
sweep's runs per second per core within 10 % of tune's).

    python benchmarks/sweep_throughput.py [--runs 1000] [--workers 2] [--rounds 2] [--optimizer random]
        [--out benchmarks/results/sweep_throughput.md]

Both fly the paper scenario (ref_pd, the full 12 s) with parameters drawn uniformly over tune's
search space (uav_sim.tuning.search.SPACE, log scale where it is), so that the two run the same
work and the figure compares the machinery: `uav-formation sweep` with a `sample` of the runs
(planned and parsed up front, each run appended to the cache as it comes, then the table, the
figures and study.md), against `tune --optimizer random --budget` the same count (populations of
--pop-size, each waited for before the next). The sweep cannot draw the QP weights, a 6-vector,
so they keep the scenario's values there. One untimed run first loads the numba kernels, so
neither side pays for that.

Each side is timed on the wall clock and in CPU seconds (this process and its forked workers,
getrusage): on a machine shared with other work the wall time depends on what else ran at that
moment, the CPU time much less. --rounds N (default 2) splits both sides into N calls each,
alternating which goes first (sweep, tune, tune, sweep, ...), so that a drifting load falls on
both; every call pays its own fixed costs (a sweep's planning, table and figures; tune's two
rollouts in the parent), so more rounds cost the sweep more.
"""

from __future__ import annotations

import argparse
import os
import resource
import shlex
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import yaml

from report_io import publish
from robustness import git_commit
from summary import machine
from uav_sim.analysis.metrics import score_trajectory
from uav_sim.config.variants import load_variant
from uav_sim.engine.inproc import run
from uav_sim.study.sweep import sweep
from uav_sim.tuning.search import SPACE, tune

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config" / "paper.yaml"
TARGET = 0.9  # the sweep's runs/s per core at least this share of tune's


def spec_text(runs: int, seed: int) -> str:
    """A sample over tune's space (the QP weights left out), as a study spec."""
    keys = {d.key: {"low": d.low, "high": d.high, "log": d.log} for d in SPACE
            if not d.key.startswith("reference_ctrl.weights")}
    doc = {"name": f"throughput-{seed}", "base": str(PAPER), "variants": ["ref_pd"],
           "sample": {"count": runs, "seed": seed, "keys": keys}}
    return yaml.safe_dump(doc, sort_keys=False)


def cpu_s() -> float:
    """CPU seconds of this process and its finished children (the workers are joined when each call ends)."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                  resource.getrusage(resource.RUSAGE_CHILDREN)))


def measured(fn, *args) -> dict[str, float]:
    """fn(*args)'s dict with the wall and CPU seconds it took."""
    c0, t0 = cpu_s(), time.perf_counter()
    out = fn(*args)
    return {**out, "wall_s": time.perf_counter() - t0, "cpu_s": cpu_s() - c0}


def time_sweep(runs: int, seed: int, workers: int, folder: Path) -> dict[str, float]:
    """One sweep of `runs` sampled runs into a new folder: wall and CPU end to end, and the runs' phase."""
    spec = folder / f"spec-{seed}.yaml"
    spec.write_text(spec_text(runs, seed))
    res = sweep(spec, folder / f"out-{seed}", workers=workers, quiet=True)
    assert res.executed == runs, (res.executed, runs)  # a new folder: nothing from a cache
    bad = runs - res.counts.get("ok", 0) - res.counts.get("unhealthy", 0)
    return {"runs": runs, "run_phase_s": res.wall_s, "failed": bad}


def time_tune(budget: int, seed: int, workers: int, pop: int, optimizer: str) -> dict[str, float]:
    """One tune of `budget` rollouts (plus its two in the parent: the warm-up and the hand gains)."""
    doc = tune([str(PAPER)], optimizer, budget, seed, pop, workers, quiet=True)
    return {"runs": doc["tuning"]["rollouts"]}


def rate_row(label: str, runs: float, wall: float, workers: int, cpu: float | None) -> str:
    per_cpu = "- | -" if cpu is None else f"{cpu:.1f} | {runs / cpu:.3f}"
    return f"| {label} | {runs:.0f} | {wall:.1f} | {runs / wall:.2f} | {runs / wall / workers:.3f} | {per_cpu} |"


def totals(side: list[dict[str, float]]) -> tuple[float, float, float]:
    """Runs, wall seconds and CPU seconds of one side's calls."""
    return tuple(sum(x[k] for x in side) for k in ("runs", "wall_s", "cpu_s"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="sweep runs, and tune rollouts, in all")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2, help="calls of each side, alternating which goes first")
    ap.add_argument("--pop-size", type=int, default=20)
    ap.add_argument("--optimizer", default="random", help="tune's optimizer (random: the sweep's workload)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sweep_throughput.md"))
    args = ap.parse_args()
    per_round = args.runs // args.rounds
    if per_round < args.pop_size or args.workers < 1:
        ap.error(f"--runs / --rounds must be at least --pop-size ({args.pop_size}), --workers >= 1")
    command = shlex.join(["python", "benchmarks/sweep_throughput.py", *sys.argv[1:]])
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    s, _ = load_variant(PAPER, "ref_pd")
    score_trajectory(run(s, "ref_pd"))  # numba kernels loaded here, before either side forks its workers
    load0 = os.getloadavg()
    sw: list[dict[str, float]] = []
    tu: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory(prefix="sweep-throughput-") as tmp:
        for r in range(args.rounds):
            for side in ("sweep", "tune") if r % 2 == 0 else ("tune", "sweep"):
                if side == "sweep":
                    sw.append(measured(time_sweep, per_round, r + 1, args.workers, Path(tmp)))
                else:
                    tu.append(measured(time_tune, per_round, r + 1, args.workers, args.pop_size, args.optimizer))
                print(f"call {r + 1}, {side}: {(sw if side == 'sweep' else tu)[-1]}", file=sys.stderr)
    load1 = os.getloadavg()
    text = report(args, command, started, sw, tu, load0, load1)
    (n_sw, wall_sw, cpu_sw), (n_tu, wall_tu, cpu_tu) = totals(sw), totals(tu)
    publish(text, args.out, {"runs": args.runs, "workers": args.workers,
                             "sweep_runs_per_s_per_core": n_sw / wall_sw / args.workers,
                             "tune_rollouts_per_s_per_core": n_tu / wall_tu / args.workers,
                             "ratio_wall": (n_sw / wall_sw) / (n_tu / wall_tu),
                             "sweep_runs_per_cpu_s": n_sw / cpu_sw, "tune_rollouts_per_cpu_s": n_tu / cpu_tu,
                             "ratio_cpu": (n_sw / cpu_sw) / (n_tu / cpu_tu)})
    return 0


def report(args: argparse.Namespace, command: str, started: str, sw: list[dict[str, float]],
           tu: list[dict[str, float]], load0: tuple[float, ...], load1: tuple[float, ...]) -> str:
    """The markdown of the measurement."""
    (n_sw, wall_sw, cpu_sw), (n_tu, wall_tu, cpu_tu) = totals(sw), totals(tu)
    phase_sw = sum(x["run_phase_s"] for x in sw)
    ratio_wall = (n_sw / wall_sw) / (n_tu / wall_tu)
    ratio_cpu = (n_sw / cpu_sw) / (n_tu / cpu_tu)

    def met(ratio: float) -> str:
        return "met" if ratio >= TARGET else "**not met**"
    default = "" if args.runs == 1000 else "; `make bench-sweep` runs the default, 1000"
    return "\n".join([
        "# Sweep throughput against tune's rollouts", "",
        f"Command: `{command}`: {args.runs} runs a side{default}; {args.rounds} call(s) of each.  ",
        f"Date: {started}; commit: {git_commit()}.  ",
        f"Machine: {machine()}.  ",
        f"Load average (1, 5, 15 min) before: {', '.join(f'{v:.1f}' for v in load0)}; after: "
        f"{', '.join(f'{v:.1f}' for v in load1)} ({os.cpu_count()} cores; on a shared machine the wall times "
        "depend on the load, the CPU times much less).", "",
        f"Both sides on {args.workers} local worker processes forked from the benchmark's process "
        "(uav_sim.study.executor), on the paper scenario (ref_pd, 12 s, 1,200 steps) with parameters drawn "
        f"uniformly over tune's search space; tune with `--optimizer {args.optimizer} --pop-size {args.pop_size}`. "
        f"Per core: the runs a second over the {args.workers} workers; per CPU-second: over the CPU time of "
        "the benchmark's process and its workers.", "",
        "| what | runs | wall (s) | runs/s | runs/s per core | CPU (s) | runs per CPU-second |",
        "|---|---|---|---|---|---|---|",
        rate_row("sweep, end to end (plan, runs, table, figures, study.md)", n_sw, wall_sw, args.workers, cpu_sw),
        rate_row("sweep, its runs only", n_sw, phase_sw, args.workers, None),
        rate_row("tune, end to end (its rollouts; two more in the parent)", n_tu, wall_tu, args.workers, cpu_tu), "",
        f"Sweep / tune, runs per second per core (wall): **{ratio_wall:.3f}** (target >= {TARGET}: "
        f"{met(ratio_wall)}); runs per CPU-second: **{ratio_cpu:.3f}** ({met(ratio_cpu)}).  ",
        f"Runs of the sweep that failed: {int(sum(x['failed'] for x in sw))}.",
    ])


if __name__ == "__main__":
    sys.exit(main())
