"""How the stack scales with the number of UAVs (issue 8): engine and lockstep graph.

    python benchmarks/scale.py [--engine-n 6 24 96] [--graph-n 6 12 24 48] [--out FILE]

Formations of N > 6 come from `uav-formation scenario new --shape grid --graph random`
(the random graph keeps the discrete consensus stable; trees and rings of 12 and more
UAVs are not, see FormationGraph.ren_spectral_radius); N = 6 is the paper scenario. The
engine rows give the median stepping time of `--repeat` runs; the lockstep rows the
clock's first-to-last /clock, next to the DDS floor measured in the same run (a bare
rclpy ping-pong between two processes, benchmarks/pingpong.py): a lockstep step is at
least one round trip.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import yaml

from report_io import publish

ROOT = Path(__file__).resolve().parents[1]


def scenario_file(n: int, folder: Path) -> Path:
    if n == 6:
        return ROOT / "config" / "paper.yaml"
    from uav_sim.generate import new_scenario

    path = folder / f"grid{n}.yaml"
    path.write_text(yaml.safe_dump(new_scenario(n, "grid", 0.8, "random", seed=0)))
    return path


def engine_rows(ns: list[int], repeat: int, folder: Path) -> list[str]:
    from uav_sim.engine import run
    from uav_sim.variants import load_variant

    rows = ["| N | steps | median wall (ms) | real-time factor |", "|---|---|---|---|"]
    for n in ns:
        s, _ = load_variant(scenario_file(n, folder), "ref_pd")
        run(s, "ref_pd")  # warm-up: numba cache, OSQP
        walls = [run(s, "ref_pd").wall_s for _ in range(repeat)]
        med = statistics.median(walls)
        rows.append(f"| {n} | {s.steps} | {med * 1e3:.0f} | {s.duration / med:.0f}x |")
    return rows


def graph_rows(ns: list[int], packs: list[int], folder: Path, floor_s: float) -> list[str]:
    from uav_sim.ros.orchestrator import run_mission
    from uav_sim.variants import load_variant

    rows = ["| N | UAV nodes per process | processes | stepping (s) | real-time factor | ms per step "
            "| per step / ping-pong floor |", "|---|---|---|---|---|---|---|"]
    for n in ns:
        s, _ = load_variant(scenario_file(n, folder), "ref_pd")
        for per in packs:
            if per > n:
                continue
            with tempfile.TemporaryDirectory() as tmp:
                try:
                    out = run_mission(s, "lockstep", Path(tmp) / "bag", nodes_per_process=per, executor="events")
                except Exception as exc:  # a row that cannot run says why, the others go on
                    rows.append(f"| {n} | {per} | - | failed: {str(exc)[:80]} | | | |")
                    continue
            step_s = out["timing"]["stepping_wall_s"]
            per_step = step_s / s.steps
            n_proc = -(-n // per) + 3  # UAV processes, the leader, the clock, recorder + view
            rows.append(f"| {n} | {per} | {n_proc} | {step_s:.1f} | {s.duration / step_s:.2f}x | "
                        f"{per_step * 1e3:.2f} | {per_step / floor_s:.0f}x |")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine-n", type=int, nargs="+", default=[6, 24, 96])
    ap.add_argument("--graph-n", type=int, nargs="+", default=[6, 12, 24, 48])
    ap.add_argument("--packs", type=int, nargs="+", default=[1, 8], help="UAV nodes per process to compare")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from pingpong import round_trips

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        floor = statistics.median(round_trips(2000, "events"))
        engine = engine_rows(args.engine_n, args.repeat, folder)
        graph = graph_rows(args.graph_n, args.packs, folder, floor)
    lines = [f"# Scale ({date.today().isoformat()})", "",
             f"Command: `python benchmarks/scale.py`; {platform.machine()}, Python {platform.python_version()}, "
             f"{time.perf_counter() - t0:.0f} s. N > 6: `scenario new --n N --shape grid --graph random --seed 0`.",
             "", "## In-process engine (ref_pd)", "", *engine, "",
             f"## Lockstep ROS 2 graph (EventsExecutor); ping-pong floor {floor * 1e6:.0f} us per round trip "
             f"(median of 2,000, same run)", "", *graph]
    publish("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
