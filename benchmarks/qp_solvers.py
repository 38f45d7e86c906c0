"""The reference controller's QP: OSQP against the other solvers of `qpsolvers`.

    python benchmarks/qp_solvers.py [--config config/paper.yaml] [--repeat 3] [--out FILE]

The QPs are the ones the virtual leader really solves: the in-process engine flies the
scenario once and every CorrectionQP.solve call is recorded (weights, G, bounds). Then:
- "OSQP (ours)": uav_reference_ctrl.qp.CorrectionQP, warm-started in mission order, as the
  leader runs it (the default solver);
- every solver qpsolvers finds, cold, through `qpsolvers.solve_qp` (min 1/2 c'Hc subject
  to G c <= hi, -G c <= -lo), including OSQP, which shows what the wrapper itself costs.
Microseconds per solve (median, p99 over all recorded QPs and `--repeat` passes) and the
largest distance of each solver's c_a from ours. Needs the `bench` extra.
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


def record_qps(config: str) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """Weights and the (G, lo, hi) of every QP the leader solves in one flight of the scenario."""
    from uav_reference_ctrl import qp as qp_module
    from uav_sim.config.variants import load_variant
    from uav_sim.engine.inproc import run

    s, _ = load_variant(config, "ref_pd")
    seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    original = qp_module.CorrectionQP.solve

    def recording(self, g, lo, hi):
        seen.append((g.copy(), lo.copy(), hi.copy()))
        return original(self, g, lo, hi)

    qp_module.CorrectionQP.solve = recording
    try:
        run(s, "ref_pd")
    finally:
        qp_module.CorrectionQP.solve = original
    return np.asarray(s.ref_ctrl.weights, dtype=float), seen


def ours(weights: np.ndarray, qps: list) -> tuple[list[float], list[np.ndarray]]:
    from uav_reference_ctrl.qp import CorrectionQP

    solvers: dict[int, CorrectionQP] = {}
    times, sols = [], []
    for g, lo, hi in qps:
        solver = solvers.setdefault(len(g), CorrectionQP(weights, len(g)))
        t = time.perf_counter()
        res = solver.solve(g, lo, hi)
        times.append(time.perf_counter() - t)
        sols.append(res.c_a)
    return times, sols


def through_qpsolvers(name: str, weights: np.ndarray, qps: list) -> tuple[list[float], list[np.ndarray | None]]:
    from qpsolvers import solve_qp

    P = np.diag(weights)
    q = np.zeros(len(weights))
    times, sols = [], []
    for g, lo, hi in qps:
        G, h = np.vstack([g, -g]), np.concatenate([hi, -lo])
        t = time.perf_counter()
        x = solve_qp(P, q, G, h, solver=name)
        times.append(time.perf_counter() - t)
        sols.append(x)
    return times, sols


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "config" / "paper.yaml"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    import qpsolvers

    weights, qps = record_qps(args.config)
    rows = ["| solver | median (us) | p99 (us) | max |c_a - c_a(ours)| | failed |", "|---|---|---|---|---|"]
    ref_times, ref = [], None
    for _ in range(args.repeat):
        t, ref = ours(weights, qps)
        ref_times += t
    rows.append(f"| OSQP (ours: CorrectionQP, warm-started) | {np.median(ref_times) * 1e6:.1f} | "
                f"{np.percentile(ref_times, 99) * 1e6:.1f} | 0 | 0 |")
    for name in sorted(qpsolvers.available_solvers):
        times, sols = [], []
        for _ in range(args.repeat):
            t, sols = through_qpsolvers(name, weights, qps)
            times += t
        failed = sum(x is None for x in sols)
        dev = max((float(np.abs(x - r).max()) for x, r in zip(sols, ref, strict=True) if x is not None),
                  default=float("nan"))
        rows.append(f"| {name} (qpsolvers {qpsolvers.__version__}, cold) | {np.median(times) * 1e6:.1f} | "
                    f"{np.percentile(times, 99) * 1e6:.1f} | {dev:.1e} | {failed} |")
    sizes = sorted({len(g) for g, _, _ in qps})
    lines = [f"# QP solvers ({date.today().isoformat()})", "",
             f"Command: `python benchmarks/qp_solvers.py`; {Path(args.config).name}: {len(qps)} QPs recorded "
             f"from one flight (6 variables, {', '.join(map(str, sizes))} constraint rows), {args.repeat} passes; "
             f"{platform.machine()}, Python {platform.python_version()}.", "", *rows]
    publish("\n".join(lines), args.out, {"osqp_median_us": float(np.median(ref_times) * 1e6),
                                         "osqp_p99_us": float(np.percentile(ref_times, 99) * 1e6)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
