"""Lockstep kill-and-respawn, N times in a row: does every run pass, with the first run's metrics to the bit?

    python benchmarks/respawn_loop.py [--runs 50] [--config FILE] [--fault kill:uav_4@6.0] [--set KEY=VALUE]
                                      [--out benchmarks/results/respawn_loop.md] [--keep-failed DIR]

Each run is `uav-formation run --mode lockstep --fault kill:uav_4@6.0 --respawn --json` on the
8-UAV circle (`uav-formation scenario new --n 8 --shape circle`, generated into a temporary
directory unless --config names a scenario), one after the other, with a progress bar. A run
passes when it exits 0 with a record. Its metric set is every metric of the record
(analysis.metrics.METRIC_KEYS) with healthy, health, scored_uavs, dropped, killed and
respawned (each newcomer's rejoin step, the step of its state and its final error), as JSON
text, so two sets are equal only if every float is equal to the last bit. The table gives the
passes, how many distinct metric sets the passes gave (1: bit-identical), the runs that
differed from the first and in what, why the failures failed, and the wall time per run.
--keep-failed DIR keeps a failed run's bag and run directory (its nodes' logs) under DIR for
a diagnosis; the others go with the loop's temporary directory.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path
from typing import Any

from report_io import publish, run_cli

ROOT = Path(__file__).resolve().parents[1]
COMPARED = ("healthy", "health", "scored_uavs", "dropped", "killed", "respawned")  # besides the metrics
RUN_TIMEOUT_S = 600


def circle8(workdir: Path) -> Path:
    """The 8-UAV circle scenario of the respawn race, generated as `scenario new` makes it."""
    path = workdir / "circle8.yaml"
    subprocess.run([sys.executable, "-m", "uav_sim.cli", "scenario", "new", "--n", "8", "--shape", "circle",
                    "--out", str(path)], check=True, capture_output=True, text=True)
    return path


def run_once(config: Path, fault: str, sets: list[str], workdir: Path) -> dict[str, Any]:
    """One mission: exit code, wall time, and its metric set (JSON text) or the error it gave."""
    bag = workdir / f"bag_{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "uav_sim.cli", "run", "--config", str(config), "--mode", "lockstep",
           "--fault", fault, "--respawn", "--bag", str(bag), "--json", *(a for kv in sets for a in ("--set", kv))]
    out, rec, last_err = run_cli(cmd, timeout_s=RUN_TIMEOUT_S)
    if out["exit"] != 0 or rec is None:
        out["error"], out["bag"] = last_err[:200], str(bag)
        return out
    from uav_sim.app.record import metric_keys

    out["metrics"] = json.dumps({k: rec.get(k) for k in (*metric_keys(), *COMPARED)}, sort_keys=True)
    return out


def _keep(run: dict[str, Any], dst: Path) -> None:
    """A failed run's bag and run directory (logs, run.json) copied to dst, and the path noted in its error."""
    bag = Path(run["bag"])
    for src in (bag, bag.with_name(bag.name + ".run")):
        if src.is_dir():
            shutil.copytree(src, dst / src.name, dirs_exist_ok=True)
    run["error"] += f" (kept in {dst})"


def report(runs: list[dict[str, Any]], command: str, scenario: str) -> str:
    """The markdown of the loop's runs."""
    import numpy as np

    passed = [r for r in runs if "metrics" in r]
    distinct = list(dict.fromkeys(r["metrics"] for r in passed))
    walls = [r["wall_s"] for r in runs]
    differ = [i + 1 for i, r in enumerate(runs) if "metrics" in r and r["metrics"] != distinct[0]]
    ref = next((i + 1 for i, r in enumerate(runs) if "metrics" in r), None)  # the first that passed
    failed = [(i + 1, r.get("error", f"exit {r['exit']}")) for i, r in enumerate(runs) if "metrics" not in r]
    lines = [f"# Lockstep kill-and-respawn loop ({date.today().isoformat()})", "",
             f"Command: `{command}`; {scenario}; {platform.machine()}, {os.cpu_count()} cores, "
             f"numpy {np.__version__}, Python {platform.python_version()}.", "",
             f"| runs | passes | distinct metric sets | bit-identical to run {ref} | wall per run (s, median / max) |",
             "|---|---|---|---|---|",
             f"| {len(runs)} | {len(passed)} | {len(distinct)} | {len(passed) - len(differ)} of {len(passed)} | "
             f"{statistics.median(walls):.1f} / {max(walls):.1f} |", ""]
    if distinct:
        first = json.loads(distinct[0])
        shown = ("J_total", "final_task_error_m", "min_separation_m", "respawned")
        lines.append(f"Run {ref} (the first that passed): "
                     + ", ".join(f"{k} {first[k]!r}" for k in shown if k in first) + ".")
    for i in differ:
        other = json.loads(runs[i - 1]["metrics"])
        keys = [k for k in first if first[k] != other.get(k)]
        lines.append(f"- run {i} differs from run {ref} in " + "; ".join(f"{k} {other.get(k)!r}" for k in keys))
    for i, why in failed:
        lines.append(f"- run {i} failed: {why}")
    return "\n".join(lines)


def _args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=50, help="missions in the loop (default 50)")
    ap.add_argument("--config", help="scenario file (default: the 8-UAV circle, generated)")
    ap.add_argument("--fault", default="kill:uav_4@6.0", help="the kill the respawn follows (default kill:uav_4@6.0)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override of every run")
    ap.add_argument("--out", help="write the table here (benchmarks/results/respawn_loop.md)")
    ap.add_argument("--keep-failed", metavar="DIR", help="copy a failed run's bag and logs here")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    if args.config and not Path(args.config).is_file():
        ap.error(f"--config {args.config}: no such file")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    from tqdm import tqdm

    command = " ".join(["python benchmarks/respawn_loop.py", f"--runs {args.runs}",
                        *([f"--config {args.config}"] if args.config else []),
                        *([f"--fault {args.fault}"] if args.fault != "kill:uav_4@6.0" else []),
                        *(f"--set {kv}" for kv in args.set)])
    with tempfile.TemporaryDirectory() as tmp:
        config = Path(args.config) if args.config else circle8(Path(tmp))
        scenario = f"scenario {args.config}" if args.config else \
            "the 8-UAV circle of `scenario new --n 8 --shape circle`"
        runs = []
        bar = tqdm(range(args.runs), desc="kill-and-respawn", unit="run", file=sys.stderr)
        signal.signal(signal.SIGTERM, signal.default_int_handler)  # `kill` stops it like Ctrl-C
        try:
            for _ in bar:
                runs.append(run_once(config, args.fault, args.set, Path(tmp)))
                if "error" in runs[-1] and args.keep_failed:
                    _keep(runs[-1], Path(args.keep_failed) / f"run_{len(runs)}")
                bar.set_postfix(passed=sum("metrics" in r for r in runs),
                                distinct=len({r["metrics"] for r in runs if "metrics" in r}))
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the runs done so far are still reported, and say so
            bar.close()
            command += f" (interrupted after {len(runs)} of {args.runs} runs)"
    publish(report(runs, command, scenario), args.out)
    passed = [r for r in runs if "metrics" in r]
    return 0 if len(passed) == len(runs) and len({r["metrics"] for r in passed}) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
