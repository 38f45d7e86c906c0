"""What a step of the virtual leader costs with each governor: the paper's QP against the braking one.

    python benchmarks/governor.py [--count 20] [--seed 1] [--out FILE]

Every step of `VirtualLeader.step` (PD, QP when near a limit, and the braking governor's
plan checks; OSQP set up beforehand, as the ROS node does) is timed with perf_counter
while the in-process engine flies the paper scenario and `--count` drawn scenarios
(uav_sim.config.draws, 4-24 UAVs, 0.5-5x the authority), each with
`reference_ctrl.governor` qp1 and brake, side by side in one run.
Reports the median, p99 and largest step time over all steps of all scenarios, and the
share of steps the braking governor slowed. The target is a governor step p99 <= 1 ms.
"""

from __future__ import annotations

import argparse
import copy
import platform
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np
from tqdm import tqdm

from report_io import publish

ROOT = Path(__file__).resolve().parents[1]
GOVERNORS = ("qp1", "brake")


def timed_flight(data: dict, source: str, governor: str) -> tuple[list[float], np.ndarray]:
    """Step times (s) of the virtual leader and the status of each step, ref_pd in process."""
    from uav_reference_ctrl import leader as leader_module
    from uav_sim.config.scenario import merge_overrides, parse_scenario
    from uav_sim.engine.inproc import run

    doc = copy.deepcopy(data)
    merge_overrides(doc, {"consensus.law": "ren", "reference_ctrl.enabled": True,
                          "reference_ctrl.governor": governor}, source)
    s = parse_scenario(doc, source, ROOT / "config")
    times: list[float] = []
    original, original_init = leader_module.VirtualLeader.step, leader_module.VirtualLeader.__init__

    def timing(self, *args):
        t = time.perf_counter()
        out = original(self, *args)
        times.append(time.perf_counter() - t)
        return out

    def prepared(self, *args, **kw):  # as the ROS node does: OSQP set up before the first timed step
        original_init(self, *args, **kw)
        self.prepare()

    leader_module.VirtualLeader.step, leader_module.VirtualLeader.__init__ = timing, prepared
    try:
        with np.errstate(all="ignore"):
            traj = run(s, "ref_pd")
    finally:
        leader_module.VirtualLeader.step, leader_module.VirtualLeader.__init__ = original, original_init
    return times, traj.qp_status[1:]


def main(argv: list[str] | None = None) -> int:
    from uav_reference_ctrl.qp import STATUS_SLOWED
    from uav_sim.config.draws import draw_scenarios
    from uav_sim.config.scenario import load_raw

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20, help="drawn scenarios besides the paper's")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out")
    args = ap.parse_args(argv)

    flights = [(load_raw(ROOT / "config" / "paper.yaml"), "config/paper.yaml")]
    flights += [(doc, meta["name"]) for doc, meta in draw_scenarios(args.seed, args.count)]
    timed_flight(flights[0][0], flights[0][1], "brake")  # compile the kernels before timing
    steps = {g: [] for g in GOVERNORS}
    paper = {}
    slowed = 0
    for doc, name in tqdm(flights, desc="scenarios", unit="run", file=sys.stderr):
        for governor in GOVERNORS:  # side by side: the same scenario, one after the other
            times, status = timed_flight(doc, name, governor)
            steps[governor].extend(times)
            if name == "config/paper.yaml":
                paper[governor] = np.percentile(np.array(times) * 1e6, [50, 99])
            if governor == "brake":
                slowed += int(np.sum(status == STATUS_SLOWED))

    def row(g: str) -> str:
        us = np.array(steps[g]) * 1e6
        p50, p99, top = np.percentile(us, 50), np.percentile(us, 99), us.max()
        return f"| {g} | {us.size:,} | {p50:.1f} | {p99:.1f} | {top:.0f} | {paper[g][0]:.1f} | {paper[g][1]:.1f} |"

    brake_p99 = float(np.percentile(np.array(steps["brake"]) * 1e6, 99))
    text = "\n".join([
        "# Virtual-leader step time by governor",
        "",
        f"`python benchmarks/governor.py --count {args.count} --seed {args.seed}`, {date.today()}, "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}.",
        "",
        f"The paper scenario and {args.count} drawn scenarios (seed {args.seed}), `ref_pd` in process, each "
        "flown with both governors one after the other. Times are of `VirtualLeader.step` (PD, QP when near a "
        "limit, governor), in microseconds.",
        "",
        "| governor | steps | median | p99 | max | paper median | paper p99 |",
        "|---|---|---|---|---|---|---|",
        row("qp1"),
        row("brake"),
        "",
        f"The braking governor slowed {slowed:,} of {len(steps['brake']):,} steps "
        f"({100 * slowed / len(steps['brake']):.1f} %). Target: p99 <= 1,000 us; measured {brake_p99:.0f} us.",
    ])
    publish(text, args.out, {"brake_p99_us": brake_p99,
                             "qp1_p99_us": float(np.percentile(np.array(steps["qp1"]) * 1e6, 99))})
    return 0


if __name__ == "__main__":
    sys.exit(main())
