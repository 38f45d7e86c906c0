"""Robustness table: every variant on many drawn scenarios (uav_sim.config.draws), in-process.

    python benchmarks/robustness.py --seed 1 --count 300 --out benchmarks/results/robustness.md
        [--workers 2] [--variants ref_pd proposed] [--legacy] [--keep-failures DIR]

Each scenario is drawn from the seed (shape, graph, vehicle preset and a manoeuvre whose
uncorrected demand is 0.5-5 times the vehicle's authority), every variant flies it with
the in-process engine, and the run is scored with uav_sim.analysis.metrics. `proposed` gets the
parameters of config/tuned/paper.yaml as overrides (a drawn scenario has no tuned file).
The markdown table counts, per variant, the runs that diverged, went over the acceleration
limits, breached the separation floor or had governor steps the QP could not solve, and
lists the worst scenarios of each kind so they can be kept as regression scenarios
(--keep-failures writes their YAML). A JSON next to the markdown holds every run.

--legacy applies consensus.rate_self_weight=0 and reference_ctrl.governor=qp1 to every run:
the behaviour before the newer consensus and governor settings. A key the loader does not
know yet is skipped with a warning.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import functools
import inspect
import io
import json
import math
import operator
import shlex
import subprocess
import sys
import time
import warnings
from collections import defaultdict
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from tqdm import tqdm

from uav_sim.analysis.metrics import METRIC_KEYS, score_trajectory
from uav_sim.config.draws import draw_scenarios
from uav_sim.config.scenario import ConfigError, Scenario, merge_overrides, parse_scenario
from uav_sim.config.variants import _OVERRIDES, VARIANTS, read_tuned
from uav_sim.engine.inproc import run
from uav_sim.study.executor import Rollouts

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "config" / "tuned" / "paper.yaml"
LEGACY = {"consensus.rate_self_weight": 0.0, "reference_ctrl.governor": "qp1"}
OPTIONAL_KEYS = ("reference_ctrl.governor",)  # may be unknown to the loader: then skipped
SEPARATION_FLOOR = 0.2  # m
DIVERGED = ("final_error_m > 1 m, or max_error_m > 10 m, or any metric not finite "
            "(NaN or infinite: the run blew up)")
FAILURES = ("errors", "diverged", "over the limits", "separation breaches", "QP infeasible")
DEFINITIONS = {
    "errors": "the run raised an exception (counted, the message kept; the benchmark goes on)",
    "diverged": DIVERGED,
    "over the limits": "accel_violation_s > 0: the true extreme points needed more acceleration than "
                       "the vehicle has at some step",
    "separation breaches": f"min_separation_m < {SEPARATION_FLOOR} m between any two UAVs at any time",
    "QP infeasible": "qp_infeasible_steps > 0: the governor relaxed its QP with slack at some step",
}
_ALLOW_UNSTABLE = "allow_unstable" in inspect.signature(parse_scenario).parameters
_MOVING_VARIANTS = ("ref_pd", "proposed")  # the ones whose reference controller keeps to the limits


def variant_overrides(variant: str, tuned: dict[str, Any], legacy: bool) -> dict[str, Any]:
    """Dotted overrides of one run: the variant's switches (plus the tuned file for proposed), then legacy."""
    extra: dict[str, Any] = {}
    if variant == "proposed":
        extra.update(tuned)
    extra.update(_OVERRIDES[variant])
    if legacy:
        extra.update(LEGACY)
    return extra


def parse(data: dict, source: str) -> Scenario:
    """parse_scenario; where the loader can refuse an unstable consensus setting, allow it: the
    benchmark measures what such a run does, it does not refuse it."""
    if _ALLOW_UNSTABLE:
        return parse_scenario(data, source, ROOT / "config", allow_unstable=True)
    return parse_scenario(data, source, ROOT / "config")


def build(doc: dict, overrides: dict[str, Any]) -> tuple[Scenario, list[str]]:
    """The scenario with the overrides applied; an optional key the loader refuses is dropped.

    Returns the scenario and the dropped keys, each with the loader's reason.
    """
    overrides = dict(overrides)
    skipped: list[str] = []
    while True:
        data = copy.deepcopy(doc)
        merge_overrides(data, overrides, doc["name"])
        try:
            return parse(data, doc["name"]), skipped
        except ConfigError as exc:
            key = next((k for k in OPTIONAL_KEYS if k in overrides and exc.key.startswith(k)), None)
            if key is None:
                raise
            skipped.append(f"{key} ({exc.problem})")
            del overrides[key]


def _finite_or_none(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def classify(metrics: dict[str, Any] | None) -> list[str]:
    """The failure kinds of one run (FAILURES; `errors` when there are no metrics)."""
    if metrics is None:
        return ["errors"]
    numbers = [v for v in metrics.values() if isinstance(v, (int, float))]
    out = []
    if (not all(math.isfinite(float(v)) for v in numbers)
            or metrics["final_error_m"] > 1.0 or metrics["max_error_m"] > 10.0):
        out.append("diverged")
    if metrics["accel_violation_s"] > 0:
        out.append("over the limits")
    if metrics["min_separation_m"] < SEPARATION_FLOOR:
        out.append("separation breaches")
    if metrics["qp_infeasible_steps"] > 0:
        out.append("QP infeasible")
    return out


def run_one(task: tuple[dict, dict, str, dict[str, Any]]) -> dict[str, Any]:
    """One scenario x variant: build, fly, score. Never raises: an exception becomes an `errors` record."""
    doc, meta, variant, overrides = task
    rec: dict[str, Any] = {"scenario": doc["name"], "index": meta.get("index"), "variant": variant,
                           "meta": meta, "skipped_overrides": [], "corrected": None, "error": None,
                           "metrics": None, "non_finite": [], "wall_s": None, "cpu_s": None}
    t0, c0 = time.perf_counter(), time.process_time()
    metrics = None
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings(), \
                contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            s, rec["skipped_overrides"] = build(doc, overrides)
            rec["corrected"] = bool(s.ref_ctrl.enabled)
            metrics = score_trajectory(run(s, variant))
    except Exception as exc:  # a run that fails is a row of the table, not the end of the benchmark
        rec["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
    rec["wall_s"] = round(time.perf_counter() - t0, 4)
    rec["cpu_s"] = round(time.process_time() - c0, 4)
    rec["failures"] = classify(metrics)
    if metrics is not None:
        rec["non_finite"] = [k for k, v in metrics.items() if isinstance(v, float) and not math.isfinite(v)]
        rec["metrics"] = {k: _finite_or_none(metrics[k]) for k in METRIC_KEYS if k in metrics}
    return rec


def _value(rec: dict, key: str) -> float:
    """A metric of a run for ranking: a run with no finite value ranks as infinitely bad."""
    m = rec["metrics"]
    v = None if m is None else m.get(key)
    return math.inf if v is None else float(v)


def _pct(values: list[float], q: float) -> str:
    if not values:
        return "-"
    v = float(np.percentile(np.array(values), q, method="inverted_cdf"))  # a run's value: inf stays inf
    return "inf" if not math.isfinite(v) else f"{v:.3g}"


def _count(n: int, total: int) -> str:
    return f"{n} ({100 * n / total:.0f} %)" if total else "0"


def _keep_worthy(rec: dict) -> list[str]:
    """Failures that make a scenario worth keeping: over the limits only counts for a variant whose
    reference controller is there to keep to them."""
    return [f for f in rec["failures"] if f != "over the limits" or rec["variant"] in _MOVING_VARIANTS]


def summary_table(records: list[dict], variants: list[str]) -> list[str]:
    head = ("| variant | runs | errors | diverged | over the limits | separation breaches | QP infeasible "
            "| final_task_error_m median | p90 | J_total median | p90 |")
    lines = [head, "|" + "---|" * 11]
    for v in variants:
        rs = [r for r in records if r["variant"] == v]
        ok = [r for r in rs if r["metrics"] is not None]
        counts = [_count(sum(f in r["failures"] for r in rs), len(rs)) for f in FAILURES]
        fte = [_value(r, "final_task_error_m") for r in ok]
        jt = [_value(r, "J_total") for r in ok]
        lines.append(f"| {v} | {len(rs)} | " + " | ".join(counts)
                     + f" | {_pct(fte, 50)} | {_pct(fte, 90)} | {_pct(jt, 50)} | {_pct(jt, 90)} |")
    return lines


def breakdown(records: list[dict], variants: list[str], field: str, bands: list[tuple[str, Any]]) -> list[str]:
    """Diverged / over the limits per variant and per value (or band) of one metadata field."""
    lines = [f"| variant | {field} | runs | diverged | over the limits | separation breaches |", "|" + "---|" * 6]
    for v in variants:
        for label, test in bands:
            rs = [r for r in records if r["variant"] == v and test(r["meta"][field])]
            if rs:
                cells = [_count(sum(f in r["failures"] for r in rs), len(rs))
                         for f in ("diverged", "over the limits", "separation breaches")]
                lines.append(f"| {v} | {label} | {len(rs)} | " + " | ".join(cells) + " |")
    return lines


def worst_lists(records: list[dict]) -> list[str]:
    """Per failure kind, the 10 worst scenarios (by the J_total of their worst run of that kind)."""
    out: list[str] = []
    for kind in FAILURES:
        by_scenario: dict[str, list[dict]] = defaultdict(list)
        for r in records:
            if kind in r["failures"]:
                by_scenario[r["scenario"]].append(r)
        out.append(f"\n### {kind}: {len(by_scenario)} scenario(s)\n")
        if not by_scenario:
            out.append("None.")
            continue
        ranked = sorted(by_scenario.values(), key=lambda rs: -max(_value(r, "J_total") for r in rs))[:10]
        if kind == "errors":
            out += ["| scenario | variants | error |", "|---|---|---|"]
            out += [f"| {rs[0]['scenario']} | {', '.join(r['variant'] for r in rs)} | {rs[0]['error']} |"
                    for rs in ranked]
            continue
        out += ["| scenario | variants | J_total | final_error_m | max_error_m | min_separation_m "
                "| accel_violation_s | qp_infeasible_steps | shape | graph | n | preset | demand | axes |",
                "|" + "---|" * 14]
        for rs in ranked:
            w = max(rs, key=lambda r: _value(r, "J_total"))
            m, meta = w["metrics"], w["meta"]
            cell = [f"{_value(w, k):.3g}" for k in ("J_total", "final_error_m", "max_error_m", "min_separation_m",
                                                    "accel_violation_s")]
            out.append(f"| {w['scenario']} | {', '.join(r['variant'] for r in rs)} | " + " | ".join(cell)
                       + f" | {m['qp_infeasible_steps']} | {meta['shape']} | {meta['graph']} | {meta['n']} "
                         f"| {meta['preset']} | {meta['demand']:.2f} | {meta['axes']} |")
    return out


def keep_failures(records: list[dict], draws: list[tuple[dict, dict]], folder: Path, header: str) -> int:
    """Write every scenario with a keep-worthy failure as YAML (the drawn file, as a user would write
    it), its metadata and failures in comments; returns how many."""
    folder.mkdir(parents=True, exist_ok=True)
    failing: dict[str, list[str]] = defaultdict(list)
    for r in records:
        kinds = _keep_worthy(r)
        if kinds:
            failing[r["scenario"]].append(f"{r['variant']}: {', '.join(kinds)}"
                                          + (f" ({r['error']})" if r["error"] else ""))
    for doc, meta in draws:
        if doc["name"] in failing:
            lines = [f"# Drawn by {header}", f"# metadata: {json.dumps(meta)}",
                     *[f"# failed {line}" for line in failing[doc["name"]]]]
            text = "\n".join(lines) + "\n" + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
            (folder / f"{doc['name']}.yaml").write_text(text)
    return len(failing)


def cpu_model() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return "unknown CPU"


def git_commit() -> str:
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" (with uncommitted changes)" if dirty else "")


def write_json(path: Path, header: dict[str, Any], records: list[dict]) -> None:
    """The header, then one line per run (valid JSON throughout: non-finite values are null)."""
    body = json.dumps(header, indent=1, allow_nan=False)
    runs = ",\n".join("  " + json.dumps(r, allow_nan=False) for r in records)
    path.write_text(body[:-2] + ',\n "runs": [\n' + runs + "\n ]\n}\n")
    json.loads(path.read_text())  # fail here, not in the reader, if it is not JSON


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=300, help="scenarios to draw")
    ap.add_argument("--out", default="benchmarks/results/robustness.md")
    ap.add_argument("--workers", type=int, default=2, help="processes running the engine")
    ap.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    ap.add_argument("--legacy", action="store_true", help="rate_self_weight 0 and the qp1 governor on every run")
    ap.add_argument("--keep-failures", metavar="DIR", help="write the failing scenarios' YAML here")
    args = ap.parse_args(argv)
    if args.count < 1 or args.workers < 1:
        ap.error("--count and --workers must be >= 1")

    command = shlex.join(["python", "benchmarks/robustness.py", *(sys.argv[1:] if argv is None else argv)])
    started = datetime.now(timezone.utc)
    tuned = read_tuned(TUNED) if "proposed" in args.variants else {}
    t_draw = time.perf_counter()
    draws = draw_scenarios(args.seed, args.count)
    t_draw = time.perf_counter() - t_draw
    overrides = {v: variant_overrides(v, tuned, args.legacy) for v in args.variants}
    skipped: list[str] = []
    with contextlib.suppress(ConfigError):  # a scenario the loader refuses shows up as an error row
        _, skipped = build(draws[0][0], overrides[args.variants[0]])  # the same keys fail for every run
    for s in skipped:
        print(f"warning: --legacy: skipping {s}", file=sys.stderr)
    tasks = [(doc, meta, v, overrides[v]) for doc, meta in draws for v in args.variants]

    wall0 = time.perf_counter()
    with tqdm(total=len(tasks), file=sys.stderr, unit="run", desc="robustness") as bar, \
            Rollouts(run_one, args.workers, progress=bar) as pool:  # the executor of sweep and tune
        records = [rec for _, rec in pool.unordered(tasks)]
    wall = time.perf_counter() - wall0
    order = {v: i for i, v in enumerate(args.variants)}
    records.sort(key=lambda r: (r["index"], order[r["variant"]]))
    per_run = float(np.mean([r["wall_s"] for r in records]))
    per_run_cpu = float(np.mean([r["cpu_s"] for r in records]))

    header = {
        "command": command, "date": started.isoformat(timespec="seconds"), "cpu": cpu_model(),
        "commit": git_commit(), "seed": args.seed, "count": args.count, "variants": args.variants,
        "legacy": args.legacy, "legacy_overrides": LEGACY if args.legacy else {}, "skipped_overrides": skipped,
        "tuned": str(TUNED.relative_to(ROOT)), "workers": args.workers, "draw_s": round(t_draw, 1),
        "wall_s": round(wall, 1), "run_s_mean": round(per_run, 4), "run_cpu_s_mean": round(per_run_cpu, 4),
        "definitions": DEFINITIONS,
    }
    legacy = "none"
    if args.legacy:
        applied = [f"{k}={v}" for k, v in LEGACY.items() if not any(s.startswith(k) for s in skipped)]
        legacy = ", ".join(applied) + (f"; skipped: {'; '.join(skipped)}" if skipped else "")
    lines = [
        f"# Robustness: {args.count} drawn scenarios x {len(args.variants)} variants (in-process engine)",
        "",
        f"Command: `{command}`  ",
        f"Date: {header['date']}; CPU: {header['cpu']}; commit: {header['commit']}  ",
        f"Legacy overrides: {legacy}. `proposed` uses the parameters of {header['tuned']}.  ",
        f"Wall time: {wall:.0f} s for {len(records)} runs on {args.workers} worker(s); per run (build, engine "
        f"and scoring, inside a worker) {per_run:.2f} s wall, {per_run_cpu:.2f} s CPU; drawing the scenarios "
        f"{t_draw:.0f} s.",
        "",
        "Scenarios from uav_sim.config.draws (seed " + str(args.seed) + "): 4-24 UAVs in a line, circle, grid, "
        "cloud, cube or sphere 0.8-1.5 m apart; tree, ring, near-neighbour or random graphs with 1-3 leader "
        "links; drones2024 or petit2016; a translation and rotations from rest to rest whose uncorrected "
        "demand ratio (peak |acceleration| of a bounding-box vertex over the authority, worst component) "
        "is drawn in 0.5-5.",
        "",
        *summary_table(records, args.variants),
        "",
        "Definitions (a run can count in several columns; medians and p90 are runs' values over the runs "
        "without errors, a non-finite value counting as infinite):",
        "",
        *[f"- {k}: {v}" for k, v in DEFINITIONS.items()],
        "",
        "## By demand ratio",
        "",
        *breakdown(records, args.variants, "demand",
                   [("0.5-1", lambda d: d <= 1.0), ("1-2", lambda d: 1.0 < d <= 2.0),
                    ("2-3.5", lambda d: 2.0 < d <= 3.5), ("3.5-5", lambda d: d > 3.5)]),
        "",
        "## By graph",
        "",
        *breakdown(records, args.variants, "graph",
                   [(g, functools.partial(operator.eq, g)) for g in ("tree", "ring", "near", "random")]),
        "",
        "## Worst scenarios",
        "",
        "Per failure kind, the 10 scenarios whose worst run of that kind has the largest J_total (its "
        "metrics shown), with the variants that failed that way. Redraw one with "
        f"`draw_scenarios({args.seed}, index + 1)[index]` (index in its name, rb<seed>-<index>-...).",
        *worst_lists(records),
    ]
    if args.keep_failures:
        kept = keep_failures(records, draws, Path(args.keep_failures), command)
        lines += ["", f"{kept} failing scenario(s) written to {args.keep_failures} (errors, diverged, separation "
                      "breaches or QP infeasible in any variant; over the limits in ref_pd or proposed)."]
    text = "\n".join(lines)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text + "\n")
    write_json(out.with_suffix(".json"), header, records)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
