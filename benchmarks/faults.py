"""Fault table: the paper scenario's metrics under the faults `uav-formation run` injects.

    python benchmarks/faults.py [--out benchmarks/results/faults.md]

Each row is one ROS 2 graph run (`uav-formation run --json`, its own free domain), scored
from its bag; with --repeat N the realtime rows run N times and show the range. Packet
loss needs root (network namespaces + nftables): without it those rows say so.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

from report_io import publish

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config" / "paper.yaml"
CASES = [
    ("no fault", "lockstep", []),
    ("no fault", "realtime", []),
    ("uav_4 killed at 6 s", "lockstep", ["--fault", "kill:uav_4@6.0"]),
    ("uav_4 killed at 6 s", "realtime", ["--fault", "kill:uav_4@6.0"]),
    ("uav_1 (leader-linked) paused 1 s at 6 s", "lockstep", ["--fault", "pause:uav_1@6.0+1.0"]),
    ("uav_1 (leader-linked) paused 1 s at 6 s", "realtime", ["--fault", "pause:uav_1@6.0+1.0"]),
    ("uav_4 killed at 6 s, respawned", "lockstep", ["--fault", "kill:uav_4@6.0", "--respawn"]),
    ("uav_4 killed at 6 s, respawned", "realtime", ["--fault", "kill:uav_4@6.0", "--respawn"]),
    ("delay 20 ms (emulated on receipt)", "realtime", ["--delay", "20"]),
    ("delay 50 ms (emulated on receipt)", "realtime", ["--delay", "50"]),
    *[(f"loss {p} % (UAV/leader links)", mode, ["--loss", str(p)]) for p in (0, 10, 20, 40)
      for mode in ("lockstep", "realtime")],
]
COLUMNS = ("J_total", "recovery_time_s", "final_task_error_m", "min_separation_m", "accel_violation_s",
           "scored_uavs", "recorded_pct", "radio_dropped_pct", "respawned_final_error_m")


def run_case(mode: str, extra: list[str], workdir: Path) -> tuple[dict | None, float, str]:
    bag = workdir / f"bag_{time.monotonic_ns()}"
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "uav_sim.cli", "run", "--config", str(PAPER), "--mode", mode,
                        "--bag", str(bag), "--json", *extra], capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if r.returncode not in (0, 1) or not r.stdout.strip():  # 1 with a record: an unhealthy run, still scored
        return None, wall, (r.stderr.strip().splitlines() or ["?"])[-1]
    rec = json.loads(r.stdout.strip().splitlines()[-1])
    respawned = rec.get("respawned") or {}
    if respawned:  # the respawned UAV's own error at the end (it is not in the formation metrics)
        rec["respawned_final_error_m"] = max(v["final_task_error_m"] for v in respawned.values())
        rec["rejoin_steps"] = [v["rejoin_step"] for v in respawned.values()]
    return rec, wall, ""


def cell(values: list) -> str:
    """One value, or the range of several runs' values."""
    nums = [v for v in values if isinstance(v, (int, float)) and v is not None]
    if len(nums) > 1 and min(nums) != max(nums):
        return f"{fmt(min(nums))}-{fmt(max(nums))}"
    return fmt(values[-1])


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each realtime row (its cells show the range)")
    ap.add_argument("--only", help="only the rows whose fault contains this text")
    args = ap.parse_args()
    from tqdm import tqdm

    cases = [c for c in CASES if not args.only or args.only in c[0]]
    todo = [(c, i) for c in cases for i in range(args.repeat if c[1] == "realtime" else 1)]
    runs: dict[tuple, list] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for (name, mode, extra), _ in tqdm(todo, file=sys.stderr):
            runs.setdefault((name, mode), []).append(run_case(mode, extra, Path(tmp)))
    rows = []
    for (name, mode), results in runs.items():
        ok = [r for r, _, _ in results if r is not None]
        walls = [w for _, w, _ in results]
        errors = [e for r, _, e in results if r is None]
        rows.append((name, mode, ok, sum(walls) / len(walls), errors))
    lines = [f"# Fault table ({date.today().isoformat()})", "",
             f"Command: `python benchmarks/faults.py --repeat {args.repeat}`; paper scenario (6 UAVs, 12 s), ref_pd; "
             f"{platform.machine()}, "
             f"Python {platform.python_version()}. Metrics from each run's bag, over the UAVs that flew to the end; "
             f"realtime rows: {args.repeat} run(s) each, cells give the range.",
             "", "| fault | mode | " + " | ".join(COLUMNS) + " | lost / rejoined | wall (s) |",
             "|---|---|" + "---|" * (len(COLUMNS) + 2)]
    for name, mode, recs, wall, errors in rows:
        if not recs:
            lines.append(f"| {name} | {mode} | failed: {errors[0]} |" + " |" * (len(COLUMNS) + 1))
            continue
        cells = [cell([r.get(c, 6 if c == "scored_uavs" else None) for r in recs]) for c in COLUMNS]
        rec = recs[-1]
        dropped = ", ".join([f"{n} at step {k} (clock)" for n, k in (rec.get("dropped") or {}).items()]
                            + [f"{n} (killed)" for n in rec.get("killed") or []
                               if n not in (rec.get("dropped") or {})]
                            + [f"rejoined at step {', '.join(map(str, sorted(r['rejoin_steps'])))}"
                               for r in recs if r.get("rejoin_steps")]) or "-"
        if errors:
            dropped += f"; {len(errors)} run(s) failed: {errors[0]}"
        lines.append(f"| {name} | {mode} | " + " | ".join(cells) + f" | {dropped} | {wall:.1f} |")
    text = "\n".join(lines)
    publish(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
