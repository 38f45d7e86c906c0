"""Delay margin of the formation: the paper scenario with every link D steps late, in process.

    python benchmarks/delay_margin.py [--out benchmarks/results/delay_margin.md]

uav_sim.engine.delayed runs the ROS graph's arithmetic (one LocalWorld per UAV) without ROS, so
the table isolates what a communication delay does to the method from what a loaded
machine does to a realtime run. Rows: consensus gain kappa; columns: delay. Each cell is
J_total / final task error (m); "div" marks a diverged formation (J_total above 1,000:
the estimates' rates grow without bound, the vehicles saturate). Three rules for a late
message: the nodes' (as it is up to 10 steps late, moved along its rates beyond), never
moved, and always moved (what the nodes did before this was measured).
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

ROOT = Path(__file__).resolve().parents[1]
KAPPAS = (1.0, 2.0, 5.0, 7.0, 8.0, 10.0)
DELAYS = (0, 1, 2, 3, 5, 10, 20)  # steps of dt = 0.01 s
DIVERGED_J = 1e3


def cell(s, delay: int, extrapolate_after: int | None) -> str:
    from uav_sim.analysis.metrics import score_scenario
    from uav_sim.engine.delayed import run_delayed

    r = run_delayed(s, delay, extrapolate_after)
    if np.isnan(r["pos"][-1]).any():
        return "div (left the 1 km box)"
    t = np.arange(s.steps + 1) * s.dt
    m = score_scenario(s, t, r["pos"], r["r_d"], r["xi_r"], r["xi_c"], r["dxi_c"], r["ddxi_c"], r["qp_status"])
    if not m["J_total"] <= DIVERGED_J:
        return f"div (J {m['J_total']:.1e})"
    return f"{m['J_total']:.3g} / {m['final_task_error_m']:.2g}"


def table(config: str, extrapolate_after: int | None, kappas, delays, bar) -> list[str]:
    from uav_sim.config.variants import load_variant

    lines = ["| kappa | " + " | ".join(f"{d * 10} ms" for d in delays) + " |", "|---|" + "---|" * len(delays)]
    for kappa in kappas:
        s, _ = load_variant(config, "ref_pd", [f"consensus.kappa={kappa:g}"], None)
        cells = []
        for d in delays:
            cells.append(cell(s, d, extrapolate_after))
            bar.update()
        lines.append(f"| {kappa:g} | " + " | ".join(cells) + " |")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "config" / "paper.yaml"))
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from tqdm import tqdm

    t0 = time.perf_counter()
    from uav_sim.core.local_world import EXTRAPOLATE_AFTER_STEPS

    with tqdm(total=3 * len(KAPPAS) * len(DELAYS), file=sys.stderr, unit="run") as bar:
        nodes = table(args.config, EXTRAPOLATE_AFTER_STEPS, KAPPAS, DELAYS, bar)
        held = table(args.config, None, KAPPAS, DELAYS, bar)
        moved = table(args.config, 0, KAPPAS, DELAYS, bar)
    lines = [f"# Delay margin ({date.today().isoformat()})", "",
             f"Command: `python benchmarks/delay_margin.py`; {Path(args.config).name}, ref_pd, in process "
             f"(uav_sim.engine.delayed); {platform.machine()}, Python {platform.python_version()}, "
             f"{time.perf_counter() - t0:.0f} s.", "",
             "Cells: J_total / final task error (m) with every UAV-UAV and UAV-leader message late by the "
             "column's delay; div = diverged (J_total > 1,000).", "",
             f"## The nodes' rule: as it is up to {EXTRAPOLATE_AFTER_STEPS} steps late, moved along its rates "
             "beyond", "", *nodes, "",
             "## Ablation: late messages always used as they are", "", *held, "",
             "## Ablation: late messages always moved to step k-1 along their own rates", "", *moved]
    text = "\n".join(lines)
    publish(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
