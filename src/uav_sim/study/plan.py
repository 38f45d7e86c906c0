"""Every run of a study, built and checked before any of them flies.

A run is a scenario document (the base file, a generated or a drawn scenario) with, in this
order, the variant's switches (and proposed's tuned parameters), the spec's `set` and the grid
point or sample applied, the same order as `uav-formation run --variant V --set ...`, so a row
of the table equals that command's run. Each run's document is parsed here, so a bad key or
value of any point is refused (one line naming the spec, the key and the point) before a
worker starts.

The run id is a stable hash of what makes the run: its final scenario document, the variant,
the seed and allow_unstable. The same run has the same id in every sweep; a changed base file
or tuned file gives new ids.
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_sim.config.draws import draw_scenarios
from uav_sim.config.generate import new_scenario
from uav_sim.config.scenario import ConfigError, Scenario, load_raw, merge_overrides, parse_scenario
from uav_sim.config.variants import _OVERRIDES, read_tuned, tuned_path
from uav_sim.study.spec import Spec

SCHEMA = 1  # part of every run id: a change of what a run means changes it


@dataclass(frozen=True)
class Task:
    """One run, as a worker needs it: the scenario parsed here already (it pickles in a few kB, several
    times faster than a worker would parse it again)."""

    run_id: str
    columns: dict[str, Any]  # the row's leading columns: scenario, variant, seed, ..., every parameter
    scenario: Scenario
    variant: str


def run_id(doc: dict[str, Any], variant: str, seed: int | None, allow_unstable: bool) -> str:
    """16 hex digits of the SHA-256 of the run's parameters as canonical JSON."""
    blob = json.dumps({"schema": SCHEMA, "scenario": doc, "variant": variant, "seed": seed,
                       "allow_unstable": allow_unstable}, sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def column_value(v: Any) -> Any:
    """A parameter as a table cell: numbers, strings and booleans as they are, the rest as JSON."""
    return v if v is None or isinstance(v, (bool, int, float, str)) else json.dumps(v)


def scenarios(spec: Spec) -> list[tuple[dict[str, Any], dict[str, Any], str, Path]]:
    """The study's scenarios: (document, columns (seed, draw_index), source, folder)."""
    where = str(spec.path)
    if spec.source == "base":
        raw = load_raw(spec.scenario)
        parse_scenario(copy.deepcopy(raw), str(spec.scenario), spec.scenario.parent, allow_unstable=True)
        return [(raw, {"seed": None}, str(spec.scenario), spec.scenario.parent)]
    out = []
    if spec.source == "generate":
        g = spec.scenario
        for seed in spec.seeds:
            try:
                doc = new_scenario(g["n"], g["shape"], g["spacing"], g["graph"], seed, g["vehicle"], g["name"])
            except ValueError as exc:
                raise ConfigError(where, "generate", str(exc).replace("--", "")) from None
            out.append((doc, {"seed": seed}, f"{where}: generate (seed {seed})", spec.path.parent))
        return out
    d = spec.scenario
    for seed in spec.seeds:
        for doc, meta in draw_scenarios(seed, d["count"], d["sizes"], d["demand"], shapes=d["shapes"],
                                        graphs=d["graphs"], presets=d["presets"]):
            out.append((doc, {"seed": seed, "draw_index": meta["index"]}, meta["name"], spec.path.parent))
    return out


def tuned_params(spec: Spec) -> dict[str, Any] | None:
    """proposed's parameters: the spec's tuned file, else the base scenario's `tuned:` key (as run reads it)."""
    if "proposed" not in spec.variants:
        return None
    path = spec.tuned
    if path is None and spec.source == "base":
        path = tuned_path(spec.scenario, load_raw(spec.scenario), None)
    return read_tuned(path) if path is not None else None


def variant_overrides(variant: str, tuned: dict[str, Any] | None) -> dict[str, Any]:
    """The variant's switches, as load_variant applies them (proposed: the tuned file, then its switches)."""
    extra = dict(_OVERRIDES[variant])
    if variant == "proposed" and tuned:
        extra.update(tuned)
        extra.update(_OVERRIDES[variant])
    return extra


def _describe(variant: str, point: dict[str, Any], columns: dict[str, Any]) -> str:
    parts = [f"variant {variant}"] + [f"{k}={column_value(v)}" for k, v in point.items()]
    parts += [f"{k} {v}" for k, v in columns.items() if v is not None]
    return ", ".join(parts)


def plan(spec: Spec) -> list[Task]:
    """Every run of the spec (scenario x point x variant), each parsed once here; ConfigError on the first bad one."""
    points = spec.points()  # load_spec refused more than MAX_RUNS runs already
    found = scenarios(spec)
    tuned = tuned_params(spec)
    extras = {v: variant_overrides(v, tuned) for v in spec.variants}
    tasks: list[Task] = []
    seen: dict[str, str] = {}
    for raw, meta, source, folder in found:
        for point in points:
            for variant in spec.variants:
                what = _describe(variant, point, meta)
                doc = copy.deepcopy(raw)
                try:
                    merge_overrides(doc, extras[variant], source)
                    merge_overrides(doc, {**spec.fixed, **point}, source)
                    rid = run_id(doc, variant, meta["seed"], spec.allow_unstable)
                    scenario = parse_scenario(doc, source, folder, allow_unstable=spec.allow_unstable)
                except ConfigError as exc:
                    raise ConfigError(str(spec.path), exc.key, f"{exc.problem} ({what})") from None
                if rid in seen:
                    raise ConfigError(str(spec.path), "", f"two runs are the same run ({seen[rid]}; {what})")
                seen[rid] = what
                columns = {"scenario": scenario.name, "variant": variant, **meta, "n_uavs": scenario.n,
                           **{k: column_value(v) for k, v in {**spec.fixed, **point}.items()}}
                tasks.append(Task(rid, columns, scenario, variant))
    return tasks
