"""Optimiser benchmark: AASCA (paper, robust) against AOA, SCA, their mealpy versions,
scipy's differential evolution, CMA-ES (BIPOP restarts) and random search.

    python benchmarks/optimizers.py [--dims 10 30] [--seeds 25] [--budget-factor 10000]
                                    [--workers 2] [--out benchmarks/results/optimizers.md]
                                    [--cache benchmarks/results/optimizer_runs.jsonl]

Every finished run is appended to the cache (JSON lines) as it completes, and runs
already in the cache are not repeated: the full protocol (about ten core-hours, most of
them mealpy's) can be run in pieces, across sessions. The table is made once every run
is done, or from whatever is done with `--report-only --partial`.

Shifted and rotated test functions on [-100, 100]^D (own implementations; shift vector and
rotation from the seed, the same for every optimiser of a seed). Reported per function
and dimension: median and IQR of the error f(x_best) - f*, Wilcoxon signed-rank
win/tie/loss (paired by seed, p < 0.05) of each AASCA variant against each peer, the
centre-bias ratio (median error shifted / median error with the optimum at the centre of
the box; >> 1 means the method is drawn to the centre), and the optimiser's own overhead
in ms per 1,000 evaluations (wall time minus time in the objective). Needs the `bench`
extra (mealpy) and cma.
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing as mp
import platform
import sys
import time
from collections import defaultdict
from datetime import date
from pathlib import Path

import numpy as np
from scipy.stats import wilcoxon

from report_io import publish
from uav_consensus.aasca import OPTIMIZERS, run

LOW, HIGH = -100.0, 100.0


# --- test functions (minimum 0 at z = 0) ----------------------------------------------------

def sphere(z):
    return (z**2).sum(1)


def ellipsoid(z):
    d = z.shape[1]
    return ((1e6 ** (np.arange(d) / max(d - 1, 1))) * z**2).sum(1)


def rosenbrock(z):
    z = z * 0.05 + 1.0  # optimum at the shift; a curved valley of useful size in the box
    return (100 * (z[:, 1:] - z[:, :-1] ** 2) ** 2 + (1 - z[:, :-1]) ** 2).sum(1)


def rastrigin(z):
    z = z * 0.0512
    return (z**2 - 10 * np.cos(2 * np.pi * z) + 10).sum(1)


def ackley(z):
    z = z * 0.32
    return (-20 * np.exp(-0.2 * np.sqrt((z**2).mean(1))) - np.exp(np.cos(2 * np.pi * z).mean(1)) + 20 + np.e)


def griewank(z):
    z = z * 6.0
    i = np.sqrt(np.arange(1, z.shape[1] + 1))
    return (z**2).sum(1) / 4000 - np.prod(np.cos(z / i), axis=1) + 1


def schwefel12(z):
    return (np.cumsum(z, axis=1) ** 2).sum(1)


def levy(z):
    w = 1 + z * 0.1 / 4
    t = np.sin(np.pi * w[:, 0]) ** 2 + ((w[:, -1] - 1) ** 2) * (1 + np.sin(2 * np.pi * w[:, -1]) ** 2)
    return t + (((w[:, :-1] - 1) ** 2) * (1 + 10 * np.sin(np.pi * w[:, :-1] + 1) ** 2)).sum(1)


FUNCTIONS = {f.__name__: f for f in (sphere, ellipsoid, rosenbrock, rastrigin, ackley, griewank, schwefel12, levy)}


def problem(name: str, dim: int, seed: int, shifted: bool):
    """f(x) = F(M (x - o)); o ~ U(-80, 80)^D (or 0), M a random rotation (seeded)."""
    rng = np.random.default_rng(10_000 * dim + seed)
    q, r = np.linalg.qr(rng.standard_normal((dim, dim)))
    rot = q * np.sign(np.diag(r))
    shift = rng.uniform(-80, 80, dim) if shifted else np.zeros(dim)
    base = FUNCTIONS[name]

    def f(X):
        X = np.atleast_2d(X)
        return base((X - shift) @ rot.T)
    return f


# --- optimisers -------------------------------------------------------------------------------

class Timed:
    """Counts evaluations and the time spent in the objective (to isolate the overhead)."""

    def __init__(self, f, budget: int):
        self.f, self.budget, self.nfev, self.t_fun, self.best = f, budget, 0, 0.0, np.inf

    def __call__(self, X):
        X = np.atleast_2d(X)
        X = X[: max(0, self.budget - self.nfev)]
        t = time.perf_counter()
        y = self.f(X)
        self.t_fun += time.perf_counter() - t
        self.nfev += len(X)
        if len(y):
            self.best = min(self.best, float(y.min()))
        return y


def run_ours(name):
    def go(f: Timed, dim: int, budget: int, seed: int):
        run(OPTIMIZERS[name]([(LOW, HIGH)] * dim, budget=budget, pop_size=30, seed=seed), f)
    return go


def run_de(f: Timed, dim: int, budget: int, seed: int):
    from scipy.optimize import differential_evolution

    pop = 15 * dim
    maxiter = max(0, budget // pop - 1)
    differential_evolution(lambda X: f(X.T), [(LOW, HIGH)] * dim, popsize=15, maxiter=maxiter, seed=seed,
                           polish=False, tol=0, atol=0, vectorized=True, updating="deferred")


def run_cma(f: Timed, dim: int, budget: int, seed: int):
    import cma

    cma.fmin2(lambda x: float(f(np.asarray(x))[0]) if f.nfev < budget else np.inf,
              np.random.default_rng(seed).uniform(LOW, HIGH, dim), 0.3 * (HIGH - LOW),
              {"bounds": [LOW, HIGH], "maxfevals": budget, "seed": seed + 1, "verbose": -9,
               "tolfun": 0, "tolx": 0, "tolfunhist": 0, "tolstagnation": budget},
              restarts=9, bipop=True, eval_initial_x=False)


def run_mealpy(kind: str):
    def go(f: Timed, dim: int, budget: int, seed: int):
        from mealpy import AOA, SCA, FloatVar

        model = {"aoa": AOA.OriginalAOA, "sca": SCA.OriginalSCA}[kind](epoch=max(1, budget // 30 - 1), pop_size=30)
        prob = {"obj_func": lambda x: float(f(x)[0]) if f.nfev < budget else 1e300,
                "bounds": FloatVar(lb=[LOW] * dim, ub=[HIGH] * dim), "minmax": "min", "log_to": None}
        model.solve(prob, seed=seed)
    return go


RUNNERS = {"aasca-paper": run_ours("aasca-paper"), "aasca-robust": run_ours("aasca-robust"),
           "aoa": run_ours("aoa"), "sca": run_ours("sca"), "mealpy-aoa": run_mealpy("aoa"),
           "mealpy-sca": run_mealpy("sca"), "de": run_de, "cmaes": run_cma, "random": run_ours("random")}
CENTRE_BIAS = ("aasca-paper", "aasca-robust", "aoa", "sca", "mealpy-aoa", "mealpy-sca", "random")


def one(task):
    opt, fname, dim, seed, shifted, budget = task
    f = Timed(problem(fname, dim, seed, shifted), budget)
    t = time.perf_counter()
    RUNNERS[opt](f, dim, budget, seed)
    wall = time.perf_counter() - t
    return task, f.best, f.nfev, (wall - f.t_fun) / max(f.nfev, 1) * 1e6  # ms per 1000 evaluations


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dims", type=int, nargs="+", default=[10, 30])
    ap.add_argument("--seeds", type=int, default=25)
    ap.add_argument("--budget-factor", type=int, default=10_000)
    ap.add_argument("--optimizers", nargs="+", default=list(RUNNERS))
    ap.add_argument("--functions", nargs="+", default=list(FUNCTIONS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    ap.add_argument("--cache", default=None, help="JSON-lines file of finished runs (read, then appended)")
    ap.add_argument("--report-only", action="store_true", help="make the table from the cache, run nothing")
    ap.add_argument("--partial", action="store_true",
                    help="make the table even if runs are missing (cells say how many seeds they hold)")
    args = ap.parse_args()
    from tqdm import tqdm

    tasks = []
    for opt, fname, dim, seed in itertools.product(args.optimizers, args.functions, args.dims, range(args.seeds)):
        budget = args.budget_factor * dim
        tasks.append((opt, fname, dim, seed, True, budget))
        if opt in CENTRE_BIAS:
            tasks.append((opt, fname, dim, seed, False, budget))
    results = {}
    overhead = defaultdict(list)
    cache = Path(args.cache) if args.cache else None
    if cache and cache.exists():
        for line in cache.read_text().splitlines():
            r = json.loads(line)
            key = (r["opt"], r["fn"], r["dim"], r["seed"], r["shifted"])
            if r["budget"] == args.budget_factor * r["dim"]:
                results[key] = r["best"]
                overhead[(r["opt"], r["dim"])].append(r["overhead"])
    todo = [] if args.report_only else [t for t in tasks if t[:5] not in results]
    done = sum(t[:5] in results for t in tasks)
    print(f"{done} of {len(tasks)} runs in the cache, {len(todo)} to run", file=sys.stderr)
    with mp.get_context("fork").Pool(args.workers) as pool:
        for task, best, nfev, ovh in tqdm(pool.imap_unordered(one, todo), total=len(todo), file=sys.stderr):
            results[task[:5]] = best
            overhead[(task[0], task[2])].append(ovh)
            assert nfev <= task[5], f"{task[0]} overspent its budget"
            if cache:
                with cache.open("a") as f:
                    f.write(json.dumps({"opt": task[0], "fn": task[1], "dim": task[2], "seed": task[3],
                                        "shifted": task[4], "budget": task[5], "best": best, "nfev": nfev,
                                        "overhead": ovh}) + "\n")
    missing = [t for t in tasks if t[:5] not in results]
    if missing and not args.partial:
        print(f"{len(missing)} runs still missing: the table is not made yet (--partial makes it from "
              "the runs that are done)", file=sys.stderr)
        return 1
    publish(report(args, results, overhead, len(tasks) - len(missing), len(tasks)), args.out)
    return 0


def _errors(results, o: str, fn: str, dim: int, seeds, shifted: bool = True) -> dict[int, float]:
    """seed -> error of the runs of (o, fn, dim) that are done."""
    return {s: results[(o, fn, dim, s, shifted)] for s in seeds if (o, fn, dim, s, shifted) in results}


def _cell(errors: dict[int, float], want: int) -> str:
    if not errors:
        return "-"
    e = np.array(list(errors.values()))
    q1, q3 = np.percentile(e, [25, 75])
    return f"{np.median(e):.3g} [{q1:.2g}, {q3:.2g}]" + (f" (n={e.size})" if e.size < want else "")


def _wilcoxon_cells(results, mine: str, opts, funcs, dims, seeds) -> list[str]:
    """win/tie/loss of `mine` against each peer, paired by seed (p < 0.05); pairs with fewer
    than 5 common seeds are left out and counted in a fourth figure."""
    cells = []
    for peer in opts:
        w = t = lo = left_out = 0
        for fn, dim in itertools.product(funcs, dims):
            a, b = _errors(results, mine, fn, dim, seeds), _errors(results, peer, fn, dim, seeds)
            common = sorted(set(a) & set(b))
            if len(common) < 5 and peer != mine:
                left_out += 1
                continue
            x, y = np.array([a[s] for s in common]), np.array([b[s] for s in common])
            if peer == mine or np.allclose(x, y) or wilcoxon(x, y).pvalue >= 0.05:
                t += 1
            elif np.median(x - y) < 0:
                w += 1
            else:
                lo += 1
        cells.append(f"{w}/{t}/{lo}" + (f" ({left_out} n/a)" if left_out else ""))
    return cells


def report(args, results, overhead, n_runs: int, n_tasks: int) -> str:
    opts, funcs, dims, seeds = args.optimizers, args.functions, args.dims, range(args.seeds)
    command = (f"python benchmarks/optimizers.py --dims {' '.join(map(str, dims))} --seeds {args.seeds} "
               f"--budget-factor {args.budget_factor}")
    lines = [f"# Optimiser benchmark ({date.today().isoformat()})", "",
             f"Command: `{command}{f' --cache {args.cache}' if args.cache else ''}"
             f"{' --report-only --partial' if n_runs < n_tasks else ''}`; {platform.machine()}, "
             f"Python {platform.python_version()}; {n_runs:,} of {n_tasks:,} runs done"
             + (" (a cell with fewer seeds than the protocol's says n=; a Wilcoxon pair needs 5 common seeds)."
                if n_runs < n_tasks else "."), "",
             f"Budget {args.budget_factor} x D evaluations, population 30 for the population methods; error = "
             "f(x_best) - f*; median [IQR] over seeds.", ""]
    for dim in dims:
        lines += [f"## D = {dim}", "", "| function | " + " | ".join(opts) + " |", "|---|" + "---|" * len(opts)]
        for fn in funcs:
            cells = [_cell(_errors(results, o, fn, dim, seeds), args.seeds) for o in opts]
            lines.append(f"| {fn} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## Wilcoxon win / tie / loss (p < 0.05, paired by seed, over functions x dimensions)", "",
              "| method | " + " | ".join(o for o in opts) + " |", "|---|" + "---|" * len(opts)]
    for mine in [o for o in ("aasca-paper", "aasca-robust") if o in opts]:
        lines.append(f"| {mine} | " + " | ".join(_wilcoxon_cells(results, mine, opts, funcs, dims, seeds)) + " |")
    biased = [o for o in opts if o in CENTRE_BIAS]
    lines += ["", "## Centre-bias ratio: median error shifted / median error centred (geometric mean over "
              "functions; >> 1: drawn to the centre of the box)", "",
              "| D | " + " | ".join(biased) + " |", "|---|" + "---|" * len(biased)]
    for dim in dims:
        cells = []
        for o in biased:
            ratios = []
            for fn in funcs:
                sh, ce = _errors(results, o, fn, dim, seeds), _errors(results, o, fn, dim, seeds, shifted=False)
                if sh and ce:
                    ratios.append((np.median(list(sh.values())) + 1e-12) / (np.median(list(ce.values())) + 1e-12))
            cells.append(f"{np.exp(np.mean(np.log(ratios))):.3g}" + (f" ({len(ratios)} fns)" if len(ratios) < len(funcs)
                                                                       else "") if ratios else "-")
        lines.append(f"| {dim} | " + " | ".join(cells) + " |")
    lines += ["", "## Optimiser overhead (ms per 1,000 evaluations, median over runs)", "",
              "| D | " + " | ".join(opts) + " |", "|---|" + "---|" * len(opts)]
    for dim in dims:
        lines.append(f"| {dim} | " + " | ".join(f"{np.median(overhead[(o, dim)]):.2f}" if overhead[(o, dim)] else "-"
                                                for o in opts) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
