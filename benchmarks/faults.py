"""Fault table: the paper scenario's metrics under the faults `uav-formation run` injects.

    python benchmarks/faults.py [--out benchmarks/results/faults.md]

Each row is one ROS 2 graph run (`uav-formation run --json`, its own free domain), scored
from its bag. Rows the stack cannot run yet (packet loss, respawn: issue 7) are listed as
not measured rather than left out.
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

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config" / "paper.yaml"
CASES = [
    ("no fault", "lockstep", []),
    ("no fault", "realtime", []),
    ("uav_4 killed at 6 s", "lockstep", ["--fault", "kill:uav_4@6.0"]),
    ("uav_4 killed at 6 s", "realtime", ["--fault", "kill:uav_4@6.0"]),
    ("uav_1 (leader-linked) paused 1 s at 6 s", "lockstep", ["--fault", "pause:uav_1@6.0+1.0"]),
    ("uav_1 (leader-linked) paused 1 s at 6 s", "realtime", ["--fault", "pause:uav_1@6.0+1.0"]),
    ("delay 20 ms (emulated on receipt)", "realtime", ["--delay", "20"]),
    ("delay 50 ms (emulated on receipt)", "realtime", ["--delay", "50"]),
]
NOT_YET = ["packet loss 10 / 20 / 40 %", "uav_4 killed at 6 s, respawned"]
COLUMNS = ("J_total", "recovery_time_s", "final_task_error_m", "min_separation_m", "accel_violation_s",
           "scored_uavs", "recorded_pct")


def run_case(mode: str, extra: list[str], workdir: Path) -> tuple[dict | None, float, str]:
    bag = workdir / f"bag_{time.monotonic_ns()}"
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "uav_sim.cli", "run", "--config", str(PAPER), "--mode", mode,
                        "--bag", str(bag), "--json", *extra], capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        return None, wall, (r.stderr.strip().splitlines() or ["?"])[-1]
    return json.loads(r.stdout.strip().splitlines()[-1]), wall, ""


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from tqdm import tqdm

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, mode, extra in tqdm(CASES, file=sys.stderr):
            record, wall, error = run_case(mode, extra, Path(tmp))
            rows.append((name, mode, record, wall, error))
    lines = [f"# Fault table ({date.today().isoformat()})", "",
             f"Command: `python benchmarks/faults.py`; paper scenario (6 UAVs, 12 s), ref_pd; {platform.machine()}, "
             f"Python {platform.python_version()}. Metrics from each run's bag, over the UAVs that flew to the end.",
             "", "| fault | mode | " + " | ".join(COLUMNS) + " | lost | wall (s) |",
             "|---|---|" + "---|" * (len(COLUMNS) + 2)]
    for name, mode, rec, wall, error in rows:
        if rec is None:
            lines.append(f"| {name} | {mode} | failed: {error} |" + " |" * (len(COLUMNS) + 1))
            continue
        cells = [fmt(rec.get(c, 6 if c == "scored_uavs" else None)) for c in COLUMNS]
        dropped = ", ".join([f"{n} at step {k} (clock)" for n, k in (rec.get("dropped") or {}).items()]
                            + [f"{n} (killed)" for n in rec.get("killed") or []
                               if n not in (rec.get("dropped") or {})]) or "-"
        lines.append(f"| {name} | {mode} | " + " | ".join(cells) + f" | {dropped} | {wall:.1f} |")
    lines += ["", "Not measured yet (issue 7 still open): " + "; ".join(NOT_YET) + "."]
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
