"""Scenario files: YAML -> validated Scenario, with one-line errors naming file and key.

Schema (keys marked * are required; the rest have the defaults shown in config/README.md):

  name*, vehicle* (preset name or mapping), duration*, dt*, formation* (n x 3),
  graph*: {edges*, leader*}, reference*: {start*, accel*},
  sim: {substeps}, consensus: {law, kappa, rate_self_weight (number or auto), allow_unstable},
  reference_ctrl: {enabled, kp, kd, ki, weights, extreme_points, rotate_offsets, include_origin,
                   drag_at_point, limit_margin, trigger_margin, governor},
  scoring: {whole_tol, recovery_tol, separation_floor, disturbance_onset, adjacent_pairs},
  health: {max_error_m, max_spread_m}
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_consensus.graph import FormationGraph, GraphError
from uav_consensus.stability import ConsensusStability, assess, auto_self_weight
from uav_reference_ctrl.accel_model import EXTREME_POINT_MODES
from uav_reference_ctrl.leader import GOVERNORS, ReferenceCtrlSettings
from uav_reference_ctrl.trajectory import AccelSegment, ReferenceTrajectory
from uav_sim.core.vehicle import VehicleParams

PRESETS = files("uav_sim.config") / "presets"  # vehicle presets shipped as package data
MAX_STEPS = 1_000_000  # steps of a mission: the engine's record holds all of them
CONSENSUS_LAWS = ("ren", "first_order", "leader_follower")


class ConfigError(ValueError):
    """A scenario or parameter file is unusable; str() is the one-line message for users."""

    def __init__(self, source: str, key: str, problem: str):
        self.source, self.key, self.problem = source, key, problem
        where = f"{source}: {key}: " if key else f"{source}: "
        super().__init__(where + problem)


@dataclass(frozen=True)
class ScoringSettings:
    whole_tol: float = 0.1  # m, task-position tolerance of whole_time_s
    recovery_tol: float | None = None  # m; None: 5 % of the smallest formation spacing
    separation_floor: float = 0.2  # m
    disturbance_onset: float | None = None  # s; None: first rotational reference segment
    adjacent_pairs: tuple[tuple[int, int], ...] | None = None  # 0-based; None: nearest neighbours


@dataclass(frozen=True)
class HealthSettings:
    """Bounds of the health checks (uav_sim.core.health); None: derived from the formation."""

    max_error_m: float | None = None  # formation error max_i |r_i - r_i^d|
    max_spread_m: float | None = None  # spread of the UAVs' frame estimates


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str
    vehicle: VehicleParams
    duration: float
    dt: float
    formation: np.ndarray  # (n, 3) r_rel,i
    graph: FormationGraph
    reference: ReferenceTrajectory
    substeps: int
    law: str
    kappa: float
    ref_ctrl: ReferenceCtrlSettings
    scoring: ScoringSettings
    rate_self_weight: float = 0.0  # consensus.rate_self_weight: own rate in the feed-forward (0: the paper)
    stability: ConsensusStability | None = field(default=None, compare=False)  # the load-time check
    allow_unstable: bool = False  # consensus.allow_unstable: a diverging law was accepted on purpose
    health: HealthSettings = HealthSettings()  # health: bounds of the run's health checks

    @property
    def n(self) -> int:
        return self.formation.shape[0]

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


class _Reader:
    """Typed access to a YAML mapping that reports errors as 'file: key.path: problem'."""

    def __init__(self, source: str, data: Any, path: str = ""):
        self.source, self.data, self.path = source, data, path
        if not isinstance(data, dict):
            self.fail("expected a mapping, got " + type(data).__name__)
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def fail(self, problem: str, name: str | None = None) -> None:
        raise ConfigError(self.source, self.key(name) if name else self.path, problem)

    def has(self, name: str) -> bool:
        return name in self.data and self.data[name] is not None

    def raw(self, name: str, default: Any = ..., required: bool = False) -> Any:
        self.used.add(name)
        if name not in self.data or self.data[name] is None:
            if required or default is ...:
                self.fail("missing required key", name)
            return default
        return self.data[name]

    def sub(self, name: str, required: bool = False) -> _Reader:
        value = self.raw(name, None if not required else ..., required)
        return _Reader(self.source, {} if value is None else value, self.key(name))

    def number(self, name: str, default: Any = ..., *, positive: bool = False,
               nonneg: bool = False, required: bool = False) -> float:
        value = self.raw(name, default, required)
        if value is None:
            return value
        return _number(self, name, value, positive, nonneg)

    def integer(self, name: str, default: Any = ..., *, minimum: int = 1) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"expected an integer, got {value!r}", name)
        if value < minimum:
            self.fail(f"must be >= {minimum}, got {value}", name)
        return value

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            self.fail(f"expected true or false, got {value!r}", name)
        return value

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            self.fail(f"expected a string, got {value!r}", name)
        if choices and value not in choices:
            self.fail(f"unknown value {value!r} (expected one of: {', '.join(choices)})", name)
        return value

    def vector(self, name: str, length: int, default: Any = ..., *, nonneg: bool = False,
               positive: bool = False, broadcast: bool = False) -> np.ndarray:
        value = self.raw(name, default)
        if broadcast and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * length
        return _vector(self, name, value, length, nonneg=nonneg, positive=positive)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            self.fail("unknown key", unknown[0])


def _number(r: _Reader, name: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        r.fail(f"expected a number, got {value!r}", name)
    value = float(value)
    if not math.isfinite(value):
        r.fail(f"must be finite, got {value}", name)
    if positive and value <= 0:
        r.fail(f"must be > 0, got {value}", name)
    if nonneg and value < 0:
        r.fail(f"must be >= 0, got {value}", name)
    return value


def _vector(r: _Reader, name: str, value: Any, length: int, *, nonneg: bool = False,
            positive: bool = False) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        r.fail(f"expected a list of {length} numbers, got {value!r}", name)
    return np.array([_number(r, f"{name}[{i}]", v, positive, nonneg) for i, v in enumerate(value)])


class _DuplicateKey(ValueError):
    pass


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, but a key given twice in one mapping is an error (PyYAML keeps
    the last one silently, so a second `dt:` would override the first without a word)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise _DuplicateKey(f"key {key!r} given twice (line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file; unreadable or malformed files raise ConfigError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), "", f"not UTF-8 text (byte {exc.start})") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader: plain data only
    except _DuplicateKey as exc:
        raise ConfigError(str(path), "", str(exc)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise ConfigError(str(path), "", f"invalid YAML{where}: {problem}") from None


def _preset_path(name: str, scenario_dir: Path) -> Path | None:
    for base in (scenario_dir / "vehicles", PRESETS):
        candidate = base / f"{name}.yaml"
        if candidate.is_file():
            return candidate
    return None


def available_presets(scenario_dir: Path) -> list[str]:
    names = set()
    for base in (scenario_dir / "vehicles", PRESETS):
        if base.is_dir():
            names.update(p.stem for p in base.glob("*.yaml"))
    return sorted(names)


def _vehicle(r: _Reader, scenario_dir: Path) -> VehicleParams:
    spec = r.raw("vehicle", required=True)
    base: dict[str, Any] = {}
    name = "custom"
    if isinstance(spec, dict) and "preset" in spec:
        spec = dict(spec)
        preset = spec.pop("preset")
        base, name = _read_preset(r, preset, scenario_dir, "vehicle.preset"), str(preset)
    elif isinstance(spec, str):
        base, name, spec = _read_preset(r, spec, scenario_dir, "vehicle"), spec, {}
    elif not isinstance(spec, dict):
        r.fail("expected a preset name or a mapping", "vehicle")
    merged = {**base, **spec}
    if isinstance(base.get("gains"), dict) and isinstance(spec.get("gains"), dict):
        merged["gains"] = {**base["gains"], **spec["gains"]}
    v = _Reader(r.source, merged, "vehicle")
    gains = v.sub("gains")
    params = VehicleParams(
        mass=v.number("mass", positive=True),
        gravity=v.number("gravity", positive=True),
        drag_model=v.string("drag_model", choices=("linear", "quadratic")),
        drag=tuple(v.vector("drag", 3, nonneg=True)),
        tilt_max=tuple(v.vector("tilt_max", 2, positive=True)),
        f_max=v.number("f_max", positive=True),
        k1z=gains.number("k1z", 100.0, positive=True),
        k2z=gains.number("k2z", 20.0, nonneg=True),
        k1_angle=gains.number("k1_angle", 100.0, positive=True),
        k2_angle=gains.number("k2_angle", 15.0, nonneg=True),
        k1_pos=tuple(gains.vector("k1_pos", 2, [1.2, 1.2], positive=True, broadcast=True)),
        k2_pos=tuple(gains.vector("k2_pos", 2, [1.0, 1.0], nonneg=True, broadcast=True)),
        velocity_feedforward=gains.boolean("velocity_feedforward", True),
        accel_feedforward=gains.boolean("accel_feedforward", True),
        name=name,
    )
    gains.finish()
    v.finish()
    if max(params.tilt_max) >= math.pi / 2:
        v.fail("tilt limits must be below pi/2 rad", "tilt_max")
    if params.f_max <= params.mass * params.gravity:
        v.fail(f"f_max {params.f_max} N cannot lift m g = {params.mass * params.gravity:.3g} N", "f_max")
    return params


def _read_preset(r: _Reader, name: Any, scenario_dir: Path, key: str) -> dict[str, Any]:
    if not isinstance(name, str):
        r.fail(f"expected a preset name, got {name!r}", key)
    path = _preset_path(name, scenario_dir)
    if path is None:
        known = ", ".join(available_presets(scenario_dir)) or "none"
        raise ConfigError(r.source, key, f"unknown vehicle preset {name!r} (known: {known})")
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "", "expected a mapping")
    return data


def _formation(r: _Reader) -> np.ndarray:
    rows = r.raw("formation", required=True)
    if not isinstance(rows, list) or not rows:
        r.fail("expected a non-empty list of [x, y, z] rows", "formation")
    form = np.array([_vector(r, f"formation[{i}]", row, 3) for i, row in enumerate(rows)])
    for i in range(len(form)):
        for j in range(i + 1, len(form)):
            if np.linalg.norm(form[i] - form[j]) < 1e-9:
                r.fail(f"UAVs {i + 1} and {j + 1} share the same offset", "formation")
    return form


def _uav_id(r: _Reader, key: str, value: Any, n: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        r.fail(f"expected a UAV id (integer), got {value!r}", key)
    if not 1 <= value <= n:
        r.fail(f"UAV id {value} out of range 1..{n}", key)
    return value - 1


def _graph(r: _Reader, n: int) -> FormationGraph:
    g = r.sub("graph", required=True)
    edges_raw = g.raw("edges", required=True)
    if not isinstance(edges_raw, list):
        g.fail("expected a list of [i, j] pairs", "edges")
    edges = []
    for k, e in enumerate(edges_raw):
        key = f"edges[{k}]"
        if not isinstance(e, (list, tuple)) or len(e) != 2:
            g.fail(f"expected a pair [i, j], got {e!r}", key)
        i, j = (_uav_id(g, key, v, n) for v in e)
        if i == j:
            g.fail(f"self-loop on UAV {i + 1}", key)
        edges.append((i, j))
    leader_raw = g.raw("leader", required=True)
    if not isinstance(leader_raw, list) or not leader_raw:
        g.fail("expected a non-empty list of UAV ids", "leader")
    leader = [_uav_id(g, f"leader[{k}]", v, n) for k, v in enumerate(leader_raw)]
    g.finish()
    try:
        return FormationGraph.from_edges(n, edges, leader)
    except GraphError as exc:
        raise ConfigError(r.source, "graph", str(exc)) from None


def _reference(r: _Reader, duration: float) -> ReferenceTrajectory:
    ref = r.sub("reference", required=True)
    start = ref.vector("start", 6)
    segs_raw = ref.raw("accel", required=True)
    if not isinstance(segs_raw, list):
        ref.fail("expected a list of [t_from, t_to, [6 values]]", "accel")
    segments = []
    for k, seg in enumerate(segs_raw):
        key = f"accel[{k}]"
        if not isinstance(seg, (list, tuple)) or len(seg) != 3:
            ref.fail(f"expected [t_from, t_to, [6 values]], got {seg!r}", key)
        t0 = _number(ref, f"{key}[0]", seg[0], nonneg=True)
        t1 = _number(ref, f"{key}[1]", seg[1], nonneg=True)
        if t1 <= t0:
            ref.fail(f"t_to ({t1}) must be after t_from ({t0})", key)
        segments.append(AccelSegment(t0, t1, _vector(ref, f"{key}[2]", seg[2], 6)))
    ref.finish()
    return ReferenceTrajectory(start, segments)


def _ref_ctrl(r: _Reader) -> ReferenceCtrlSettings:
    c = r.sub("reference_ctrl")
    d = ReferenceCtrlSettings()
    out = ReferenceCtrlSettings(
        enabled=c.boolean("enabled", d.enabled),
        kp=c.vector("kp", 6, list(d.kp), nonneg=True, broadcast=True),
        kd=c.vector("kd", 6, list(d.kd), nonneg=True, broadcast=True),
        ki=c.vector("ki", 6, list(d.ki), nonneg=True, broadcast=True),
        weights=c.vector("weights", 6, list(d.weights), positive=True, broadcast=True),
        extreme_points=c.string("extreme_points", d.extreme_points, EXTREME_POINT_MODES),
        rotate_offsets=c.boolean("rotate_offsets", d.rotate_offsets),
        include_origin=c.boolean("include_origin", d.include_origin),
        drag_at_point=c.boolean("drag_at_point", d.drag_at_point),
        limit_margin=c.number("limit_margin", d.limit_margin, nonneg=True),
        trigger_margin=c.number("trigger_margin", d.trigger_margin, nonneg=True),
        governor=c.string("governor", d.governor, GOVERNORS),
    )
    if out.limit_margin >= 1:
        c.fail("must be < 1 (fraction of the limit interval)", "limit_margin")
    c.finish()
    return out


def _scoring(r: _Reader, n: int) -> ScoringSettings:
    s = r.sub("scoring")
    pairs_raw = s.raw("adjacent_pairs", None)
    pairs = None
    if pairs_raw is not None:
        if not isinstance(pairs_raw, list) or not pairs_raw:
            s.fail("expected a non-empty list of [i, j] pairs", "adjacent_pairs")
        pairs = []
        for k, p in enumerate(pairs_raw):
            key = f"adjacent_pairs[{k}]"
            if not isinstance(p, (list, tuple)) or len(p) != 2:
                s.fail(f"expected a pair [i, j], got {p!r}", key)
            pairs.append(tuple(_uav_id(s, key, v, n) for v in p))
        pairs = tuple(pairs)
    out = ScoringSettings(
        whole_tol=s.number("whole_tol", 0.1, positive=True),
        recovery_tol=s.number("recovery_tol", None, positive=True),
        separation_floor=s.number("separation_floor", 0.2, nonneg=True),
        disturbance_onset=s.number("disturbance_onset", None, nonneg=True),
        adjacent_pairs=pairs,
    )
    s.finish()
    return out


def _health(r: _Reader) -> HealthSettings:
    h = r.sub("health")
    out = HealthSettings(max_error_m=h.number("max_error_m", None, positive=True),
                         max_spread_m=h.number("max_spread_m", None, positive=True))
    h.finish()
    return out


def _consensus(r: _Reader, graph: FormationGraph, dt: float,
               allow_unstable: bool) -> tuple[str, float, ConsensusStability, bool]:
    """consensus: {law, kappa, rate_self_weight, allow_unstable}, checked for stability.

    rate_self_weight `auto` (the default) keeps the paper's law where it converges well and
    stabilises it elsewhere (uav_consensus.stability). An explicit setting that diverges is
    refused unless allow_unstable (the key, or --allow-unstable), for the ablation.
    """
    cons = r.sub("consensus")
    law = cons.string("law", "ren", CONSENSUS_LAWS)
    kappa = cons.number("kappa", 5.0, positive=True)
    raw_w = cons.raw("rate_self_weight", "auto")
    weight = None if raw_w == "auto" else _number(cons, "rate_self_weight", raw_w, nonneg=True)
    allow_unstable = cons.boolean("allow_unstable", False) or allow_unstable
    cons.finish()
    if kappa * dt >= 1.0:
        raise ConfigError(r.source, "consensus.kappa", f"kappa * dt = {kappa * dt:.3g} must be < 1 for a stable step")
    stability = assess(graph, law, kappa, dt, weight)
    if not stability.stable and not allow_unstable:
        if weight is None:
            fix = "no own-rate weight stabilises this graph: add links or lower kappa"
        else:
            w, rho = auto_self_weight(graph, kappa, dt)
            fix = f"use rate_self_weight: auto ({w:.3g}, spectral radius {rho:.4f})" if rho < 1.0 \
                else "add links or lower kappa"
        raise ConfigError(r.source, "consensus.rate_self_weight" if weight is not None else "consensus",
                          f"the discrete consensus diverges on this graph: spectral radius "
                          f"{stability.spectral_radius:.4f} >= 1 at kappa {kappa:g}, dt {dt:g}; "
                          f"{fix}, or give --allow-unstable")
    return law, kappa, stability, allow_unstable


def parse_scenario(data: Any, source: str, scenario_dir: Path | None = None, *,
                   allow_unstable: bool = False) -> Scenario:
    """Validate a scenario mapping (already read from YAML).

    allow_unstable: accept a consensus setting that diverges (as consensus.allow_unstable).
    """
    scenario_dir = scenario_dir or Path(".")
    r = _Reader(source, data)
    name = r.string("name")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}", name) or ".." in name:
        # it names folders (compare writes runs/<name>/...): no path may lead out of them
        r.fail(f"{name!r}: letters, digits, '.', '_' and '-' only (it names the run folder)", "name")
    vehicle = _vehicle(r, scenario_dir)
    duration = r.number("duration", positive=True, required=True)
    dt = r.number("dt", positive=True, required=True)
    if dt > duration:
        r.fail(f"dt ({dt}) is longer than the mission ({duration})", "dt")
    steps = duration / dt
    if steps > MAX_STEPS:  # the engine keeps every step of every UAV in memory
        r.fail(f"duration / dt = {steps:.3g} steps; at most {MAX_STEPS:,} (e.g. 10,000 s at 100 Hz)", "duration")
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        r.fail(f"duration {duration} is not a whole number of dt = {dt} steps", "duration")
    formation = _formation(r)
    graph = _graph(r, formation.shape[0])
    reference = _reference(r, duration)
    sim = r.sub("sim")
    substeps = sim.integer("substeps", 4)
    sim.finish()
    law, kappa, stability, unstable_ok = _consensus(r, graph, dt, allow_unstable)
    ref_ctrl = _ref_ctrl(r)
    scoring = _scoring(r, formation.shape[0])
    health = _health(r)
    r.raw("tuned", None)  # resolved by load_scenario
    r.finish()
    return Scenario(name, source, vehicle, duration, dt, formation, graph, reference,
                    substeps, law, kappa, ref_ctrl, scoring, stability.weight, stability, unstable_ok,
                    health=health)


def set_path(data: dict, dotted: str, value: Any, source: str = "--set") -> None:
    """Apply one `key.path=value` override to a raw scenario mapping."""
    keys = dotted.split(".")
    if not all(keys):
        raise ConfigError(source, dotted, "empty key in path")
    node = data
    for k in keys[:-1]:
        if node.get(k) is None:
            node[k] = {}
        if node is data and k == "vehicle" and isinstance(node[k], str):
            node[k] = {"preset": node[k]}  # override fields of a named preset
        if not isinstance(node[k], dict):
            raise ConfigError(source, dotted, f"{k!r} is not a mapping")
        node = node[k]
    node[keys[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """'a.b=value' -> ('a.b', yaml-parsed value)."""
    if "=" not in text:
        raise ConfigError("--set", text, "expected key.path=value")
    key, _, raw = text.partition("=")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        raise ConfigError("--set", key, f"cannot parse value {raw!r}") from None
    return key.strip(), value


def merge_overrides(data: dict, overrides: dict[str, Any], source: str) -> None:
    """Apply a flat {dotted.key: value} mapping (tuned files, variants) onto raw data."""
    for key, value in overrides.items():
        set_path(data, key, value, source)


def load_raw(path: str | Path) -> dict:
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "", "expected a mapping at the top level")
    return data


def load_scenario(path: str | Path, overrides: list[str] | None = None,
                  extra: dict[str, Any] | None = None, *, allow_unstable: bool = False) -> Scenario:
    """Read, override (`extra` first, then `--set` strings) and validate a scenario file."""
    path = Path(path)
    data = load_raw(path)
    if extra:
        # valid as written too (its stability is judged on the final scenario, below)
        parse_scenario(data, str(path), path.parent, allow_unstable=True)
        merge_overrides(data, extra, str(path))
    for text in overrides or []:
        key, value = parse_override(text)
        set_path(data, key, value)
    return parse_scenario(data, str(path), path.parent, allow_unstable=allow_unstable)


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return [float(x) for x in v.ravel()] if v.ndim == 1 else [_plain(r) for r in v]
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return float(v)
    return v


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """Self-contained mapping of a validated scenario (vehicle inlined, every option explicit).

    parse_scenario() of it gives back an equal Scenario; nodes and bags carry this form.
    """
    v = s.vehicle
    rc = s.ref_ctrl
    sc = s.scoring
    return {
        "name": s.name,
        "vehicle": {
            "mass": v.mass, "gravity": v.gravity, "drag_model": v.drag_model, "drag": _plain(v.drag),
            "tilt_max": _plain(v.tilt_max), "f_max": v.f_max,
            "gains": {"k1z": v.k1z, "k2z": v.k2z, "k1_angle": v.k1_angle, "k2_angle": v.k2_angle,
                      "k1_pos": _plain(v.k1_pos), "k2_pos": _plain(v.k2_pos),
                      "velocity_feedforward": v.velocity_feedforward, "accel_feedforward": v.accel_feedforward},
        },
        "duration": s.duration,
        "dt": s.dt,
        "formation": _plain(s.formation),
        "graph": {"edges": [[i + 1, j + 1] for i, j in s.graph.edges()],
                  "leader": [int(i) + 1 for i in np.flatnonzero(s.graph.leader_links)]},
        "reference": {"start": _plain(s.reference.start),
                      "accel": [[seg.t_from, seg.t_to, _plain(seg.accel)] for seg in s.reference.segments]},
        "sim": {"substeps": s.substeps},
        "consensus": {"law": s.law, "kappa": s.kappa, "rate_self_weight": s.rate_self_weight,
                      "allow_unstable": s.allow_unstable},
        "reference_ctrl": {"enabled": rc.enabled, "kp": _plain(rc.kp), "kd": _plain(rc.kd), "ki": _plain(rc.ki),
                           "weights": _plain(rc.weights), "extreme_points": rc.extreme_points,
                           "rotate_offsets": rc.rotate_offsets, "include_origin": rc.include_origin,
                           "drag_at_point": rc.drag_at_point, "limit_margin": rc.limit_margin,
                           "trigger_margin": rc.trigger_margin, "governor": rc.governor},
        "scoring": {"whole_tol": sc.whole_tol, "recovery_tol": sc.recovery_tol,
                    "separation_floor": sc.separation_floor, "disturbance_onset": sc.disturbance_onset,
                    "adjacent_pairs": None if sc.adjacent_pairs is None
                    else [[i + 1, j + 1] for i, j in sc.adjacent_pairs]},
        "health": {"max_error_m": s.health.max_error_m, "max_spread_m": s.health.max_spread_m},
    }


def dump_scenario(s: Scenario, path: str | Path) -> Path:
    """Write scenario_to_dict(s) as YAML (the file a node or a bag carries)."""
    path = Path(path)
    path.write_text(yaml.safe_dump(scenario_to_dict(s), sort_keys=False))
    return path
