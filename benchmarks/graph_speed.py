"""Speed of the ROS 2 graph: lockstep real-time factor, start-up time,
realtime timer jitter, neighbour-message latency and CPU per node.

    python benchmarks/graph_speed.py [--config config/paper.yaml] [--repeat 3] [--out FILE]

Every configuration runs `--repeat` times; the table gives medians. Stepping time is the
clock node's first-to-last /clock (start-up excluded); start-up is from spawning the
processes to every endpoint matched. Realtime runs once with each executor; latency is
from a node's publish call to the receiver's callback (uav_sim.analysis.latency), for either.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
from datetime import date
from pathlib import Path

import numpy as np

from report_io import publish
from uav_sim.config.options import MissionOptions
from uav_sim.config.variants import load_variant
from uav_sim.ros.launch.orchestrator import run_mission

ROOT = Path(__file__).resolve().parents[1]


def mission(config: Path, mode: str, executor: str, per_process: int) -> dict:
    s, _ = load_variant(config, "ref_pd")
    with tempfile.TemporaryDirectory() as tmp:
        out = run_mission(s, MissionOptions(config, mode=mode, bag=Path(tmp) / "bag", executor=executor,
                                            nodes_per_process=per_process))
    out["duration"] = s.duration
    return out


def lockstep_rows(config: Path, repeat: int) -> list[str]:
    rows = ["| executor | UAV nodes per process | stepping (s, median) | real-time factor | start-up (s, median) |",
            "|---|---|---|---|---|"]
    for executor in ("events", "single"):
        for per in (1, 6):
            runs = [mission(config, "lockstep", executor, per) for _ in range(repeat)]
            step = statistics.median(r["timing"]["stepping_wall_s"] for r in runs)
            start = statistics.median(r["timing"]["startup_s"] for r in runs)
            rows.append(f"| {executor} | {per} | {step:.2f} | {runs[0]['duration'] / step:.1f}x | {start:.2f} |")
    return rows


def realtime_rows(config: Path) -> list[str]:
    rows = ["| executor | node | period mean / std / p99 / max (ms) | missed periods | latency p50 / p99 (ms) "
            "| CPU during the mission (cores) |", "|---|---|---|---|---|---|"]
    for executor in ("events", "single"):
        out = mission(config, "realtime", executor, 1)
        wall = out["timing"]["mission_wall_s"]
        for r in out["reports"]:
            if r.get("role") not in ("uav", "leader", "recorder"):
                continue
            p = r.get("period_ms")
            per = f"{p['mean']:.2f} / {p['std']:.2f} / {p['p99']:.2f} / {p['max']:.1f}" if p else "-"
            lat = r.get("latency_ms")
            lat_s = f"{lat['p50']:.2f} / {lat['p99']:.2f}" if lat else "-"
            cpu = (r.get("mission_cpu_s") or float("nan")) / max(wall, 1e-9)
            rows.append(f"| {executor} | {r['node']} | {per} | {r.get('missed_periods', '-')} | {lat_s} | {cpu:.2f} |")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "config" / "paper.yaml"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", help="also write the tables to this markdown file")
    args = ap.parse_args()
    config = Path(args.config)
    s, _ = load_variant(config, "ref_pd")
    head = [f"ROS 2 graph, {s.name} ({s.n} UAVs, {s.steps} steps of {s.dt} s), variant ref_pd, "
            f"{platform.machine()}, {np.__name__} {np.__version__}, Python {platform.python_version()}, "
            f"{date.today().isoformat()}.", ""]
    text = "\n".join(head + ["Lockstep:", ""] + lockstep_rows(config, args.repeat)
                     + ["", "Realtime (100 Hz), one process per node:", ""] + realtime_rows(config))
    publish(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
