"""`uav-formation tune`: search the cooperation parameters by in-process rollouts.

Search space (SPACE below, bounds documented there) over the `ref_pd` variant:
consensus gain, reference PD gains, QP weights (translational / rotational), the
authority margin and the horizontal position-controller gains.

Objective, averaged over the given scenarios (lower is better):
    J_total + 0.5 recovery_time_s + 0.5 whole_time_s + 10 final_task_error_m
    + 20 accel_violation_s                      (a second over the limits costs 20)
    + 0.05 qp_infeasible_steps
    + (10 + 500 (0.2 - min_separation_m))  if min_separation_m < 0.2 m
Rollouts of a population run on the shared executor (uav_sim.study.executor, as `sweep`'s
runs do): worker processes forked after a first rollout here, so the numba kernels compiled
once in the parent are shared, with a progress bar.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import date
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_consensus.aasca import OPTIMIZERS as AASCA_FAMILY
from uav_consensus.aasca import BoundsError, PopulationOptimizer
from uav_sim.config.scenario import ConfigError
from uav_sim.study.executor import Rollouts


@dataclass(frozen=True)
class Dimension:
    key: str  # documented name of the searched quantity
    low: float
    high: float
    log: bool  # searched on a log scale

    def value(self, u: float) -> float:
        return float(math.exp(u)) if self.log else float(u)

    @property
    def box(self) -> tuple[float, float]:
        return (math.log(self.low), math.log(self.high)) if self.log else (self.low, self.high)


SPACE = (
    Dimension("consensus.kappa", 1.0, 20.0, True),
    Dimension("reference_ctrl.kp", 0.5, 12.0, True),
    Dimension("reference_ctrl.kd", 0.5, 12.0, True),
    Dimension("reference_ctrl.weights.translation", 0.1, 10.0, True),
    Dimension("reference_ctrl.weights.rotation", 0.1, 10.0, True),
    Dimension("reference_ctrl.limit_margin", 0.05, 0.6, False),
    Dimension("vehicle.gains.k1_pos", 0.3, 3.0, True),
    Dimension("vehicle.gains.k2_pos", 0.3, 3.0, True),
)
TUNERS = ("aasca", "aasca-robust", "de", "cmaes", "random")


def to_params(u: np.ndarray) -> dict[str, Any]:
    """A point of the search box -> the tuned-parameter mapping `proposed` reads."""
    v = {d.key: d.value(x) for d, x in zip(SPACE, u, strict=True)}
    params = {k: val for k, val in v.items() if not k.startswith("reference_ctrl.weights")}
    params["reference_ctrl.weights"] = [v["reference_ctrl.weights.translation"]] * 3 + \
        [v["reference_ctrl.weights.rotation"]] * 3  # full precision: the file reproduces the rollout
    return params


def objective(m: dict[str, Any]) -> float:
    """The tuning objective of one run's metrics (module docstring)."""
    # final_task_error_m: distance from the uncorrected task at the end, so slowing the
    # reference (small J, task not done) does not pay
    f = (m["J_total"] + 0.5 * m["recovery_time_s"] + 0.5 * m["whole_time_s"] + 10.0 * m["final_task_error_m"]
         + 20.0 * m["accel_violation_s"] + 0.05 * m["qp_infeasible_steps"])
    if m["min_separation_m"] < 0.2:
        f += 10.0 + 500.0 * (0.2 - m["min_separation_m"])
    return float(f) if math.isfinite(f) else 1e9


def evaluate(configs: Sequence[str], params: dict[str, Any] | None) -> float:
    """Mean objective of `ref_pd` with these parameters over the scenarios."""
    import copy

    from uav_sim.analysis.metrics import score_trajectory
    from uav_sim.config.scenario import load_raw, merge_overrides, parse_scenario
    from uav_sim.config.variants import _OVERRIDES
    from uav_sim.engine.inproc import run

    values = []
    for cfg in configs:
        if cfg not in _RAW:
            _RAW[cfg] = load_raw(cfg)
        data = copy.deepcopy(_RAW[cfg])
        merge_overrides(data, {**_OVERRIDES["ref_pd"], **(params or {})}, cfg)
        s = parse_scenario(data, cfg, Path(cfg).parent)
        values.append(objective(score_trajectory(run(s, "ref_pd"))))
    return float(np.mean(values))


_RAW: dict[str, dict] = {}  # scenario files read once per process


_CONFIGS: list[str] = []


def _eval_point(u: np.ndarray) -> float:
    return evaluate(_CONFIGS, to_params(u))


class Evaluator:
    """Vectorised objective over a batch of points, on `workers` forked processes (Rollouts)."""

    def __init__(self, configs: Sequence[str], workers: int, progress: Any = None):  # a tqdm bar
        global _CONFIGS
        _CONFIGS = list(configs)
        evaluate(_CONFIGS, None)  # compile / load every kernel before forking
        self.rollouts = Rollouts(_eval_point, workers, progress=progress)
        self.nfev = 0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        out = np.array(self.rollouts.map(list(X)))  # in the batch's order, whichever worker ran a point
        self.nfev += len(X)
        return out

    def close(self) -> None:
        self.rollouts.close()


def _run_family(name: str, f: Evaluator, box, budget: int, pop: int, seed: int) -> tuple[np.ndarray, float]:
    key = {"aasca": "aasca-paper"}.get(name, name)
    opt: PopulationOptimizer = AASCA_FAMILY[key](box, budget=budget, pop_size=pop, seed=seed)
    while not opt.done:
        X = opt.ask()
        opt.tell(X, f(X))
    return opt.best_x, opt.best_f


def _run_de(f: Evaluator, box, budget: int, pop: int, seed: int) -> tuple[np.ndarray, float]:
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    lo, hi = np.array(box).T
    pop = max(5, pop)  # scipy's minimum; an explicit initial population fixes the size
    init = lo + qmc.LatinHypercube(d=len(box), seed=seed).random(pop) * (hi - lo)
    maxiter = max(0, budget // pop - 1)  # evaluations: pop x (maxiter + 1) <= budget
    res = differential_evolution(lambda X: f(X.T), box, init=init, maxiter=maxiter, seed=seed,
                                 polish=False, tol=0, atol=0, vectorized=True, updating="deferred")
    return res.x, float(res.fun)


def _run_cmaes(f: Evaluator, box, budget: int, pop: int, seed: int) -> tuple[np.ndarray, float]:
    import cma

    lo, hi = np.array(box).T
    es = cma.CMAEvolutionStrategy((lo + hi) / 2, 0.3 * float(np.min(hi - lo)),
                                  {"bounds": [list(lo), list(hi)], "popsize": pop, "seed": seed + 1,
                                   "verbose": -9, "maxfevals": budget})
    best_x, best_f, used = None, math.inf, 0
    while not es.stop() and used < budget:
        X = es.ask(number=min(pop, budget - used))
        y = f(np.array(X))
        used += len(X)
        i = int(np.argmin(y))
        if y[i] < best_f:
            best_x, best_f = np.array(X[i]), float(y[i])
        if len(X) == pop:
            es.tell(X, list(y))
    return best_x, best_f


def tune(configs: Sequence[str], optimizer: str, budget: int, seed: int, pop_size: int = 20,
         workers: int = 2, quiet: bool = False) -> dict[str, Any]:
    """Search SPACE; returns the tuned-parameter document (params + provenance)."""
    from tqdm import tqdm

    if optimizer not in TUNERS:
        raise ConfigError("--optimizer", "", f"unknown optimizer {optimizer!r} (expected one of {', '.join(TUNERS)})")
    if pop_size < 2:
        raise ConfigError("--pop-size", "", f"must be >= 2, got {pop_size}")
    if budget < pop_size:
        raise ConfigError("--budget", "", f"budget ({budget}) must be at least the population size ({pop_size})")
    box = [d.box for d in SPACE]
    t0 = time.perf_counter()
    with tqdm(total=budget, desc=f"tune ({optimizer})", unit="rollout", disable=quiet) as bar:
        f = Evaluator(configs, workers, bar)
        try:
            baseline = evaluate(configs, None)
            if optimizer == "de":
                x, fx = _run_de(f, box, budget, pop_size, seed)
            elif optimizer == "cmaes":
                x, fx = _run_cmaes(f, box, budget, pop_size, seed)
            else:
                try:
                    x, fx = _run_family(optimizer, f, box, budget, pop_size, seed)
                except BoundsError as exc:
                    raise ConfigError("tune", "", str(exc)) from None
        finally:
            f.close()
    return {
        "params": to_params(x),
        "tuning": {
            "objective": float(fx), "ref_pd_objective": float(baseline), "optimizer": optimizer,
            "budget": budget, "rollouts": f.nfev, "seed": seed, "pop_size": pop_size, "configs": list(configs),
            "wall_s": round(time.perf_counter() - t0, 1), "date": date.today().isoformat(),
            "space": {d.key: [d.low, d.high, "log" if d.log else "linear"] for d in SPACE},
        },
    }


def write_tuned(doc: dict[str, Any], out: str | Path, command: str) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    header = ("# Tuned parameters for `--variant proposed` (uav-formation tune).\n"
              f"# Made by: {command}\n")
    out.write_text(header + yaml.safe_dump(doc, sort_keys=False))
    return out
