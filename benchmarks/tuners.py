"""Tuner comparison on the tuning objective at equal budget: AASCA (paper and
robust), differential evolution, CMA-ES and random search, several seeds each.

    python benchmarks/tuners.py [--config config/paper.yaml] [--budget 300] [--seeds 3] [--out FILE]

Also measures the rollout throughput behind the tuner (rollouts per second on the
worker processes).
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np

from report_io import publish
from uav_sim.tuning.search import TUNERS, tune

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", action="append", default=None)
    ap.add_argument("--budget", type=int, default=300)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--pop-size", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out")
    args = ap.parse_args()
    configs = args.config or [str(ROOT / "config" / "paper.yaml")]
    rows, baseline, rollouts, wall = [], None, 0, 0.0
    for name in TUNERS:
        values = []
        for seed in range(1, args.seeds + 1):
            t = time.perf_counter()
            doc = tune(configs, name, args.budget, seed, args.pop_size, args.workers, quiet=True)
            wall += time.perf_counter() - t
            rollouts += doc["tuning"]["rollouts"]
            values.append(doc["tuning"]["objective"])
            baseline = doc["tuning"]["ref_pd_objective"]
        v = np.array(values)
        rows.append(f"| {name} | {np.median(v):.3f} | {v.min():.3f} | {v.max():.3f} | "
                    + ", ".join(f"{x:.3f}" for x in v) + " |")
        print(rows[-1], file=sys.stderr)
    text = "\n".join([
        f"Tuner comparison ({date.today().isoformat()}, {platform.machine()}, Python {platform.python_version()}): "
        f"`python benchmarks/tuners.py --budget {args.budget} --seeds {args.seeds}` on "
        + ", ".join(Path(c).name for c in configs) + f"; hand gains (ref_pd) score {baseline:.3f}.", "",
        "| tuner | median objective | best | worst | per seed |", "|---|---|---|---|---|", *rows, "",
        f"Rollout throughput: {rollouts} rollouts in {wall:.0f} s = {rollouts / wall:.1f} rollouts/s "
        f"on {args.workers} workers (tuner overhead included).",
    ])
    publish(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
