"""Realtime kill-and-respawn from the warm standby: how soon does a killed UAV publish again?

    python benchmarks/respawn_standby.py [--runs 5] [--config FILE] [--fault kill:uav_4@4.0]
        [--respawn-after 0] [--duration 12] [--out benchmarks/results/respawn_standby.md]

Each run is `uav-formation run --mode realtime --fault kill:uav_4@4.0 --respawn --respawn-after 0
--set duration=12 --json` (the paper scenario unless --config names another), one after the
other, with a progress bar. Per run: the exit code, `respawned.uav_4.back_after_kill_s` (wall
seconds from the kill step's due time, t0 + k dt, to the standby's first message: an upper
bound on the time from the kill, which cannot come sooner), the rejoin step, the state's step,
the UAV's final error, the missed periods and the run's health. The worst run is the figure.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import date
from pathlib import Path
from typing import Any

from report_io import publish, run_cli

ROOT = Path(__file__).resolve().parents[1]
RUN_TIMEOUT_S = 600


def run_once(args: argparse.Namespace, workdir: Path) -> dict[str, Any]:
    """One realtime mission with a kill and a respawn: what the record says about the respawn."""
    bag = workdir / f"bag_{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "uav_sim.cli", "run", "--config", str(args.config), "--mode", "realtime",
           "--fault", args.fault, "--respawn", "--respawn-after", str(args.respawn_after),
           "--set", f"duration={args.duration}", "--bag", str(bag), "--json"]
    out, rec, last_err = run_cli(cmd, timeout_s=RUN_TIMEOUT_S)
    if rec is None:
        out["error"] = last_err[:200]
        return out
    node = args.fault.split(":")[1].split("@")[0]
    back = (rec.get("respawned") or {}).get(node) or {}
    out.update(back=back.get("back_after_kill_s"), rejoin_step=back.get("rejoin_step"),
               state_step=back.get("state_from_step"), final_m=back.get("final_task_error_m"),
               missed_pct=rec.get("missed_periods_pct"), healthy=rec.get("healthy"), health=rec.get("health", ""))
    return out


def report(runs: list[dict[str, Any]], command: str) -> str:
    """The markdown of the runs, and the worst back-after-kill time."""
    import numpy as np

    backs = [r["back"] for r in runs if r.get("back") is not None]
    lines = [f"# Realtime respawn from the warm standby ({date.today().isoformat()})", "",
             f"Command: `{command}`; {platform.machine()}, {os.cpu_count()} cores, numpy {np.__version__}, "
             f"Python {platform.python_version()}. Back after kill: wall seconds from the kill step's due "
             "time to the standby's first message (an upper bound on the time from the kill).", "",
             "| run | exit | back after kill (s) | state step | rejoin step | final error (m) | missed periods (%) "
             "| healthy |", "|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(runs, 1):
        if "error" in r:
            lines.append(f"| {i} | {r['exit']} | failed: {r['error']} | | | | | |")
            continue
        def num(x: Any, f: str = ".3f") -> str:
            return "-" if x is None else format(x, f)
        lines.append(f"| {i} | {r['exit']} | {num(r['back'])} | {r['state_step']} | {r['rejoin_step']} | "
                     f"{num(r['final_m'])} | {num(r['missed_pct'], '.1f')} | {r['healthy']} {r['health'][:80]} |")
    lines.append("")
    if backs:
        lines.append(f"Worst of {len(runs)} runs: {max(backs):.3f} s (median {statistics.median(backs):.3f} s); "
                     f"{len(backs)} of {len(runs)} runs published again.")
    else:
        lines.append(f"No run of {len(runs)} published again.")
    return "\n".join(lines)


def _args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="missions (default 5; the worst is the figure)")
    ap.add_argument("--config", default=str(ROOT / "config" / "paper.yaml"),
                    help="scenario file (default: the paper's)")
    ap.add_argument("--fault", default="kill:uav_4@4.0", help="the kill (default kill:uav_4@4.0)")
    ap.add_argument("--respawn-after", type=float, default=0.0, help="mission seconds from kill to rejoin (default 0)")
    ap.add_argument("--duration", type=float, default=12.0, help="mission seconds (default 12)")
    ap.add_argument("--out", help="write the table here (benchmarks/results/respawn_standby.md)")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    if not Path(args.config).is_file():
        ap.error(f"--config {args.config}: no such file")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    from tqdm import tqdm

    command = (f"python benchmarks/respawn_standby.py --runs {args.runs} --fault {args.fault} "
               f"--respawn-after {args.respawn_after:g} --duration {args.duration:g}")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in tqdm(range(args.runs), desc="realtime respawn", unit="run", file=sys.stderr):
            runs.append(run_once(args, Path(tmp)))
    publish(report(runs, command), args.out)
    return 0 if all(r.get("back") is not None for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
