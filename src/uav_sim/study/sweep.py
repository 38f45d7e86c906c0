"""`uav-formation sweep SPEC --out DIR`: run a parameter study and write its table, figures and summary.

    spec -> plan (every run built and parsed, nothing flown yet)
         -> the runs whose id is not in DIR's cache, on the executor (uav_sim.study.executor),
            each appended to DIR/runs.jsonl as it comes back
         -> DIR/runs.parquet + runs.csv rebuilt from the cache, in the spec's order
         -> DIR/figures/<parameter>.png and DIR/study.md

Locally the first run to do flies in this process before the workers are forked, so that the
numba kernels it compiles or loads are theirs too (as tune does).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from uav_sim.study.executor import Rollouts
from uav_sim.study.figures import write_figures
from uav_sim.study.plan import Task, plan
from uav_sim.study.runs import lost_row, run_task
from uav_sim.study.spec import Spec, load_spec
from uav_sim.study.summary import write_summary
from uav_sim.study.table import append, build_table, open_cache, read_cache, seed_cache, write_table

NOT_DONE = ("lost",)  # cached rows of these statuses are run again


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did: its runs, how many it ran now and took from the cache, the table and files."""

    spec: Spec
    runs: int
    executed: int
    reused: int
    table: pd.DataFrame
    files: list[Path]
    wall_s: float
    where: str

    @property
    def counts(self) -> dict[str, int]:
        """Runs of each status (ok, unhealthy, error, lost)."""
        return {k: int(v) for k, v in self.table["status"].value_counts().items()}


def _execute(todo: list[Task], pool: Rollouts, out: Path, quiet: bool, local_warmup: bool) -> int:
    """Run `todo`, each row appended to the cache as it comes; how many ran."""
    from tqdm import tqdm

    if not todo:
        return 0
    with open_cache(out) as cache, \
            tqdm(total=len(todo), desc="sweep", unit="run", disable=quiet, file=sys.stderr) as bar:
        rest = todo
        if local_warmup:  # here, before the fork: the workers inherit what it compiled and loaded
            append(cache, run_task(todo[0]))
            bar.update(1)
            rest = todo[1:]
        pool.progress = bar
        for _, row in pool.unordered(rest, on_error=lost_row):
            append(cache, row)
    return len(todo)


def sweep(spec_path: str | Path, out: str | Path, workers: int = 2, scheduler: str | None = None,
          quiet: bool = False, command: str = "uav-formation sweep") -> SweepResult:
    """Run the study of spec_path into folder out (module docstring); ConfigError before anything
    runs when the spec, a run of it or the scheduler cannot be used."""
    spec = load_spec(spec_path)
    tasks = plan(spec)
    out = Path(out)
    with Rollouts(run_task, workers, scheduler) as pool:
        out.mkdir(parents=True, exist_ok=True)
        seed_cache(out)
        done = {rid for rid, row in read_cache(out).items() if row.get("status") not in NOT_DONE}
        todo = [t for t in tasks if t.run_id not in done]
        t0 = time.perf_counter()
        executed = _execute(todo, pool, out, quiet, local_warmup=scheduler is None and workers > 1)
        wall = time.perf_counter() - t0
        where = pool.where
    cached = read_cache(out)
    params = list(dict.fromkeys([*spec.swept, *spec.fixed]))
    table = build_table([cached[t.run_id] for t in tasks], params)
    files = write_table(table, out)
    log_keys = [k for k, r in spec.sample[2].items() if r.log] if spec.sample else []
    figures = write_figures(table, list(spec.swept), out, log_keys, workers if scheduler is None else 1)
    facts = {"executed": executed, "reused": len(tasks) - executed, "wall_s": wall, "where": where,
             "command": command}
    files += [*figures, write_summary(spec, table, list(spec.swept), facts, figures, out)]
    return SweepResult(spec, len(tasks), executed, len(tasks) - executed, table, files, wall, where)
