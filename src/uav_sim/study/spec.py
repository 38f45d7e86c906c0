"""The study spec of `uav-formation sweep`: a small YAML file that says which runs a study makes.

    name: paper-kappa               # optional: the title of study.md (default: the file's stem)
    base: ../paper.yaml             # exactly one of base / generate / draw (paths: from the spec's folder)
    # generate: {n: 8, shape: circle, spacing: 0.8, graph: random, vehicle: drones2024}
    # draw: {count: 20, sizes: [4, 10], demand: [0.5, 5]}
    variants: [ref_pd, proposed]    # default [ref_pd]
    seeds: [1, 2, 3]                # generate (graph: random) and draw only: base has nothing random
    set: {duration: 4.0}            # fixed overrides of every run (dotted keys, as --set takes them)
    grid: {consensus.kappa: [2, 5, 10], reference_ctrl.kp: [1, 3]}
    # sample: {count: 50, seed: 7, keys: {consensus.kappa: {low: 1, high: 20, log: true}}}
    tuned: ../tuned/paper.yaml      # proposed's parameters (default: the base scenario's tuned: key)
    allow_unstable: false           # true: fly a consensus setting that diverges instead of refusing it

What a seed means: the in-process engine has no noise, so a run of a given scenario is the same
every time. A seed only makes scenarios: the random graph of `generate` (new_scenario's seed)
and the draw of `draw` (draw_scenarios(seed, count): `count` scenarios a seed).

This module checks the spec's own shape (load_spec); every run's scenario is then built and
parsed before anything flies (uav_sim.study.plan), so an unknown scenario key or a bad value of
any grid point stops the sweep with one line, as a bad --set does.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uav_sim.config.draw_layout import GRAPHS as DRAW_GRAPHS
from uav_sim.config.draw_layout import SHAPES as DRAW_SHAPES
from uav_sim.config.draws import PRESETS
from uav_sim.config.generate import GRAPHS, SHAPES
from uav_sim.config.reader import Reader, load_yaml, short
from uav_sim.config.variants import VARIANTS

SOURCES = ("base", "generate", "draw")
MAX_RUNS = 100_000  # every run is built and parsed up front


@dataclass(frozen=True)
class Range:
    """How `sample` draws one key: uniform in [low, high] (on a log scale if log), or one of choices."""

    low: float = 0.0
    high: float = 1.0
    log: bool = False
    integer: bool = False
    choices: tuple[Any, ...] = ()

    def draw(self, rng: np.random.Generator) -> Any:
        """One value."""
        if self.choices:
            return self.choices[int(rng.integers(len(self.choices)))]
        lo, hi = (math.log(self.low), math.log(self.high)) if self.log else (self.low, self.high)
        u = float(rng.uniform(lo, hi))
        v = math.exp(u) if self.log else u
        return int(round(v)) if self.integer else v


@dataclass(frozen=True)
class Spec:
    """A checked study spec (module docstring)."""

    path: Path
    name: str
    source: str  # one of SOURCES
    scenario: Any  # base: the scenario file's Path; generate / draw: their mapping
    variants: tuple[str, ...]
    seeds: tuple[int, ...] | None
    fixed: dict[str, Any]
    grid: dict[str, list[Any]] | None
    sample: tuple[int, int, dict[str, Range]] | None  # (count, seed, ranges)
    tuned: Path | None
    allow_unstable: bool
    text: str

    @property
    def swept(self) -> tuple[str, ...]:
        """The keys the study varies (grid or sample), in the spec's order."""
        return tuple(self.grid or (self.sample[2] if self.sample else ()))

    @property
    def runs(self) -> int:
        """How many runs the spec makes at most (a sample's duplicates are flown once), counted
        before anything is built."""
        points = math.prod(len(v) for v in self.grid.values()) if self.grid else \
            (self.sample[0] if self.sample else 1)
        scenarios = 1 if self.source == "base" else len(self.seeds) * (
            self.scenario["count"] if self.source == "draw" else 1)
        return points * scenarios * len(self.variants)

    def points(self) -> list[dict[str, Any]]:
        """Every combination of the grid, or the sample's draws (duplicates dropped); [{}] for neither."""
        if self.grid:
            keys = list(self.grid)
            return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*self.grid.values())]
        if self.sample:
            count, seed, ranges = self.sample
            rng = np.random.default_rng(seed)
            out: list[dict[str, Any]] = []
            for _ in range(count):
                point = {k: r.draw(rng) for k, r in ranges.items()}
                if point not in out:
                    out.append(point)
            return out
        return [{}]


def _path(r: Reader, name: str, folder: Path) -> Path:
    path = Path(os.path.normpath(folder / r.string(name)))
    if not path.is_file():
        r.fail(f"no such file {path} (paths are read from the spec's folder)", name)
    return path


def _keyed(r: Reader, name: str) -> Reader:
    """A mapping of dotted scenario keys; each key checked as --set checks it."""
    sub = r.sub(name)
    for key in sub.data:
        if not isinstance(key, str) or not key or not all(key.split(".")):
            sub.fail(f"expected dotted scenario keys such as consensus.kappa, got {short(key)}")
    return sub


def _grid(r: Reader) -> dict[str, list[Any]]:
    g = _keyed(r, "grid")
    if not g.data:
        g.fail("is empty: give each swept key a list of values")
    out = {}
    for key in list(g.data):
        values = g.raw(key)
        if not isinstance(values, list) or not values:
            g.fail(f"expected a non-empty list of values, got {short(values)}", key)
        if any(values[i] in values[:i] for i in range(len(values))):
            g.fail(f"a value is listed twice in {short(values)}", key)
        out[key] = values
    return out


def _range(r: Reader) -> Range:
    if r.has("choices"):
        choices = r.raw("choices")
        if not isinstance(choices, list) or not choices:
            r.fail(f"expected a non-empty list, got {short(choices)}", "choices")
        r.finish()
        return Range(choices=tuple(choices))
    low, high = r.number("low", required=True), r.number("high", required=True)
    log, integer = r.boolean("log", False), r.boolean("integer", False)
    r.finish()
    if not low < high:
        r.fail(f"low ({low:g}) must be below high ({high:g})")
    if log and low <= 0:
        r.fail(f"a log scale needs low > 0, got {low:g}", "low")
    return Range(low, high, log, integer)


def _sample(r: Reader) -> tuple[int, int, dict[str, Range]]:
    s = r.sub("sample")
    count = s.integer("count", ...)
    seed = s.integer("seed", 0, minimum=0)
    keys = _keyed(s, "keys")
    if not keys.data:
        keys.fail("is empty: give each sampled key {low, high} or {choices}")
    ranges = {}
    for key in list(keys.data):
        ranges[key] = _range(keys.sub(key))
    s.finish()
    return count, seed, ranges


def _seeds(r: Reader, source: str, scenario: Any) -> tuple[int, ...] | None:
    if not r.has("seeds"):
        return None if source == "base" else (0,)
    if source == "base":
        r.fail("a scenario file has nothing random to seed (the in-process engine has no noise: a run is "
               "the same every time); seeds make scenarios, with generate (graph: random) or draw", "seeds")
    seeds = r.raw("seeds")
    if not isinstance(seeds, list) or not seeds or \
            not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        r.fail(f"expected a non-empty list of integers >= 0, got {short(seeds)}", "seeds")
    if len(set(seeds)) != len(seeds):
        r.fail(f"a seed is listed twice in {short(seeds)}", "seeds")
    if source == "generate" and scenario.get("graph", "tree") != "random" and len(seeds) > 1:
        r.fail(f"graph {scenario.get('graph', 'tree')} has nothing random: every seed would make the same "
               "scenario (give graph: random, or one seed)", "seeds")
    return tuple(seeds)


def _generate(r: Reader) -> dict[str, Any]:
    g = r.sub("generate")
    out = {"n": g.integer("n", ...), "shape": g.string("shape", "line", SHAPES),
           "spacing": g.number("spacing", 0.8, positive=True), "graph": g.string("graph", "tree", GRAPHS),
           "vehicle": g.string("vehicle", "drones2024"), "name": g.raw("name", None)}
    if out["name"] is not None and not isinstance(out["name"], str):
        g.fail(f"expected a string, got {short(out['name'])}", "name")
    g.finish()
    return out


def _pair(r: Reader, name: str, default: tuple[Any, Any], integer: bool) -> tuple[Any, Any]:
    value = r.raw(name, list(default))
    ok = isinstance(value, list) and len(value) == 2 and all(
        isinstance(v, int if integer else (int, float)) and not isinstance(v, bool) for v in value)
    if not ok:
        r.fail(f"expected [low, high] ({'integers' if integer else 'numbers'}), got {short(value)}", name)
    return tuple(value)


def _draw(r: Reader) -> dict[str, Any]:
    d = r.sub("draw")
    out: dict[str, Any] = {"count": d.integer("count", ...), "sizes": _pair(d, "sizes", (4, 24), True),
                           "demand": _pair(d, "demand", (0.5, 5.0), False)}
    for name, allowed in (("shapes", DRAW_SHAPES), ("graphs", DRAW_GRAPHS), ("presets", PRESETS)):
        value = d.raw(name, list(allowed))
        if not isinstance(value, list) or not value or any(v not in allowed for v in value):
            d.fail(f"expected a non-empty list of {', '.join(allowed)}, got {short(value)}", name)
        out[name] = tuple(value)
    d.finish()
    if not 2 <= out["sizes"][0] <= out["sizes"][1]:
        d.fail(f"must be 2 <= low <= high, got {list(out['sizes'])}", "sizes")
    if not 0 < out["demand"][0] <= out["demand"][1]:
        d.fail(f"must be 0 < low <= high, got {list(out['demand'])}", "demand")
    return out


def _variants(r: Reader) -> tuple[str, ...]:
    value = r.raw("variants", ["ref_pd"])
    if not isinstance(value, list) or not value or any(v not in VARIANTS for v in value):
        r.fail(f"expected a non-empty list of {', '.join(VARIANTS)}, got {short(value)}", "variants")
    if len(set(value)) != len(value):
        r.fail(f"a variant is listed twice in {short(value)}", "variants")
    return tuple(value)


def load_spec(path: str | Path) -> Spec:
    """Read and check a study spec; ConfigError (one line: file, key, problem) on anything wrong."""
    path = Path(path)
    data = load_yaml(path)
    r = Reader(str(path), data)
    folder = path.parent
    given = [s for s in SOURCES if r.has(s)]
    if len(given) != 1:
        r.fail(f"give exactly one of {', '.join(SOURCES)}" + (f" (got {', '.join(given)})" if given else ""))
    source = given[0]
    scenario = {"base": lambda: _path(r, "base", folder), "generate": lambda: _generate(r),
                "draw": lambda: _draw(r)}[source]()
    if r.has("grid") and r.has("sample"):
        r.fail("give grid or sample, not both")
    grid = _grid(r) if r.has("grid") or "grid" in data else None
    sample = _sample(r) if r.has("sample") or "sample" in data else None
    name = r.string("name", path.stem)
    spec = Spec(path, name, source, scenario, _variants(r), _seeds(r, source, scenario),
                dict(_keyed(r, "set").data), grid, sample, _path(r, "tuned", folder) if r.has("tuned") else None,
                r.boolean("allow_unstable", False), path.read_text(encoding="utf-8"))
    r.finish()
    overlap = sorted(set(spec.fixed) & set(spec.swept))
    if overlap:
        r.fail("is swept and fixed (in set) at once", overlap[0])
    if spec.runs > MAX_RUNS:
        r.fail(f"{spec.runs:,} runs; at most {MAX_RUNS:,} in one study")
    return spec
