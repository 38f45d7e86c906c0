"""Fly every variant of one scenario in process and compare them, through the launcher's API.

    python examples/compare_variants.py [--config config/paper.yaml] [--set duration=4.0]

The same runs as `uav-formation compare --mode inproc`, from a script: one MissionOptions a
variant, uav_sim.app.run for each, and the RunRecords side by side.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_sim.app import MissionOptions, run
from uav_sim.config.variants import VARIANTS

PAPER = Path(__file__).resolve().parents[1] / "config" / "paper.yaml"
COLUMNS = ("J_total", "rms_error_m", "recovery_time_s", "accel_violation_s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(PAPER), help="scenario YAML (default: the paper's)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE", help="override a scenario key")
    args = ap.parse_args(argv)

    records = [run(MissionOptions(args.config, variant, overrides=args.set)) for variant in VARIANTS]
    print(f"{records[0].scenario}: {records[0].n_uavs} UAVs, {records[0].steps} steps, in process")
    print(f"{'variant':<16}" + "".join(f"{c:>18}" for c in COLUMNS) + f"{'healthy':>9}")
    for r in records:
        print(f"{r.variant:<16}" + "".join(f"{r.metrics[c]:>18.4g}" for c in COLUMNS) + f"{r.healthy!s:>9}")
    by = {r.variant: r.metrics["J_total"] for r in records}
    print(f"proposed against ref_pd: J_total {100.0 * (by['proposed'] / by['ref_pd'] - 1.0):+.1f} %")
    return 0 if all(r.healthy for r in records) else 1


if __name__ == "__main__":
    raise SystemExit(main())
