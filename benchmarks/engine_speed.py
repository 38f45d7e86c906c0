"""Real-time factor of the in-process engine (target: >= 100x for the paper scenario).

Each variant is run once to warm up (numba cache, OSQP set-up), then `--repeat` times;
the table reports the median and the spread of the stepping wall time (scoring excluded).

    python benchmarks/engine_speed.py [--config config/paper.yaml] [--repeat 30] [--out FILE]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from datetime import date
from pathlib import Path

from report_io import publish
from uav_sim.config.variants import VARIANTS, load_variant
from uav_sim.engine.inproc import run

ROOT = Path(__file__).resolve().parents[1]


def measure(config: Path, variant: str, repeat: int) -> list[float]:
    scenario, _ = load_variant(config, variant)
    run(scenario, variant)  # warm-up
    return [run(scenario, variant).wall_s for _ in range(repeat)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "config" / "paper.yaml"))
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--out", help="also write the table to this markdown file")
    args = ap.parse_args()
    config = Path(args.config)
    scenario, _ = load_variant(config, "ref_pd")
    lines = [
        f"In-process engine, {scenario.name}: {scenario.n} UAVs, {scenario.steps} steps of "
        f"{scenario.dt} s ({scenario.duration} s simulated), {args.repeat} runs per variant.",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"{date.today().isoformat()}.",
        "",
        "| variant | median wall (ms) | min (ms) | max (ms) | real-time factor (median) |",
        "|---|---|---|---|---|",
    ]
    t0 = time.perf_counter()
    for variant in VARIANTS:
        walls = measure(config, variant, args.repeat)
        med = statistics.median(walls)
        lines.append(f"| {variant} | {med * 1e3:.1f} | {min(walls) * 1e3:.1f} | {max(walls) * 1e3:.1f} "
                     f"| {scenario.duration / med:.0f}x |")
    text = "\n".join(lines)
    publish(text, args.out)
    print(f"\n(total {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
