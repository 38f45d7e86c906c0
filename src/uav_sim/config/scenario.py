"""Scenario files: YAML -> validated Scenario, with one-line errors naming file and key.

Schema (keys marked * are required; the rest have the defaults shown in config/README.md):

  name*, vehicle* (preset name or mapping), duration*, dt*, formation* (n x 3),
  graph*: {edges*, leader*}, reference*: {start*, accel*},
  sim: {substeps}, consensus: {law, kappa, rate_self_weight (number or auto), allow_unstable},
  reference_ctrl: {enabled, kp, kd, ki, weights, extreme_points, rotate_offsets, include_origin,
                   drag_at_point, limit_margin, trigger_margin, governor},
  scoring: {whole_tol, recovery_tol, separation_floor, disturbance_onset, adjacent_pairs},
  health: {max_error_m, max_spread_m},
  safety: {enabled, hear (near | neighbours | all), near_m, radius_m, gamma, accel_share, lag_margin_m, ghost_s}

This module checks the sections and turns them into a Scenario (uav_sim.config.model); the YAML
reading and value checks are in uav_sim.config.reader, vehicle presets in uav_sim.config.presets
and `--set` overrides in uav_sim.config.overrides. Their public names are re-exported here, so
`from uav_sim.config.scenario import ...` is the one import a caller needs.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_consensus.graph import FormationGraph, GraphError
from uav_consensus.stability import ConsensusStability, assess, auto_self_weight
from uav_reference_ctrl.accel_model import EXTREME_POINT_MODES
from uav_reference_ctrl.leader import GOVERNORS, ReferenceCtrlSettings
from uav_reference_ctrl.trajectory import AccelSegment, ReferenceTrajectory
from uav_sim.config.model import SAFETY_HEAR, ConfigError, HealthSettings, SafetySettings, Scenario, ScoringSettings
from uav_sim.config.overrides import merge_overrides, parse_override, set_path
from uav_sim.config.presets import PRESETS, available_presets, read_vehicle
from uav_sim.config.reader import Reader, check_number, check_vector, load_raw, load_yaml, short
from uav_sim.config.vehicle_params import VehicleParams

__all__ = [
    "CONSENSUS_LAWS", "MAX_STEPS", "PRESETS", "ConfigError", "HealthSettings", "Scenario", "ScoringSettings",
    "available_presets", "dump_scenario", "load_raw", "load_scenario", "load_yaml", "merge_overrides",
    "parse_override", "parse_scenario", "scenario_to_dict", "set_path",
]

MAX_STEPS = 1_000_000  # steps of a mission: the engine's record holds all of them
REACH_MARGIN = 10.0  # reference accelerations up to this many times f_max / mass are accepted
CONSENSUS_LAWS = ("ren", "first_order", "leader_follower")


def _formation(r: Reader) -> np.ndarray:
    rows = r.raw("formation", required=True)
    if not isinstance(rows, list) or not rows:
        r.fail("expected a non-empty list of [x, y, z] rows", "formation")
    form = np.array([check_vector(r, f"formation[{i}]", row, 3) for i, row in enumerate(rows)])
    for i in range(len(form)):
        for j in range(i + 1, len(form)):
            if np.linalg.norm(form[i] - form[j]) < 1e-9:
                r.fail(f"UAVs {i + 1} and {j + 1} share the same offset", "formation")
    return form


def _uav_id(r: Reader, key: str, value: Any, n: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        r.fail(f"expected a UAV id (integer), got {short(value)}", key)
    if not 1 <= value <= n:
        r.fail(f"UAV id {value} out of range 1..{n}", key)
    return value - 1


def _graph(r: Reader, n: int) -> FormationGraph:
    g = r.sub("graph", required=True)
    edges_raw = g.raw("edges", required=True)
    if not isinstance(edges_raw, list):
        g.fail("expected a list of [i, j] pairs", "edges")
    edges = []
    for k, e in enumerate(edges_raw):
        key = f"edges[{k}]"
        if not isinstance(e, (list, tuple)) or len(e) != 2:
            g.fail(f"expected a pair [i, j], got {short(e)}", key)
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


def _check_reach(ref: Reader, key: str, accel: np.ndarray, vehicle: VehicleParams, radius: float) -> None:
    """Refuse a reference acceleration no vehicle of this scenario could follow.

    A UAV's thrust gives it at most f_max / mass of acceleration, so a formation whose reference
    accelerates faster cannot be tracked by any UAV of it; a UAV at distance r from the formation's
    origin also needs |alpha| r for an angular acceleration alpha. Up to REACH_MARGIN times that
    is accepted (the reference controller and its governor exist to slow a demand beyond the
    limits, and `check` reports it); beyond, the value is a typo or hostile (1e12 flew silently).
    """
    reach = vehicle.f_max / vehicle.mass
    lin = float(np.linalg.norm(accel[:3]))
    if lin > REACH_MARGIN * reach:
        ref.fail(f"linear acceleration {lin:.3g} m/s^2 is beyond any UAV's reach: more than {REACH_MARGIN:g} "
                 f"x f_max / mass = {REACH_MARGIN * reach:.3g} m/s^2", key)
    ang = float(np.linalg.norm(accel[3:]))
    if radius > 1e-9 and ang * radius > REACH_MARGIN * reach:
        ref.fail(f"angular acceleration {ang:.3g} rad/s^2 moves a UAV {radius:.3g} m out at {ang * radius:.3g} "
                 f"m/s^2: more than {REACH_MARGIN:g} x f_max / mass = {REACH_MARGIN * reach:.3g} m/s^2", key)


def _reference(r: Reader, duration: float, vehicle: VehicleParams, formation: np.ndarray) -> ReferenceTrajectory:
    ref = r.sub("reference", required=True)
    radius = float(np.linalg.norm(formation, axis=1).max())
    start = ref.vector("start", 6)
    segs_raw = ref.raw("accel", required=True)
    if not isinstance(segs_raw, list):
        ref.fail("expected a list of [t_from, t_to, [6 values]]", "accel")
    segments = []
    for k, seg in enumerate(segs_raw):
        key = f"accel[{k}]"
        if not isinstance(seg, (list, tuple)) or len(seg) != 3:
            ref.fail(f"expected [t_from, t_to, [6 values]], got {short(seg)}", key)
        t0 = check_number(ref, f"{key}[0]", seg[0], nonneg=True)
        t1 = check_number(ref, f"{key}[1]", seg[1], nonneg=True)
        if t1 <= t0:
            ref.fail(f"t_to ({t1}) must be after t_from ({t0})", key)
        accel = check_vector(ref, f"{key}[2]", seg[2], 6)
        _check_reach(ref, f"{key}[2]", accel, vehicle, radius)
        segments.append(AccelSegment(t0, t1, accel))
    # overlapping segments add: their sum is bounded too (ends sort before starts at one time)
    events = sorted([(s.t_from, 1, k) for k, s in enumerate(segments)]
                    + [(s.t_to, 0, k) for k, s in enumerate(segments)])
    total = np.zeros(6)
    for t, starts, k in events:
        total = total + segments[k].accel if starts else total - segments[k].accel
        if starts:
            _check_reach(ref, f"accel (the segments at t = {t:g} together)", total, vehicle, radius)
    ref.finish()
    return ReferenceTrajectory(start, segments)


def _ref_ctrl(r: Reader) -> ReferenceCtrlSettings:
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


def _scoring(r: Reader, n: int) -> ScoringSettings:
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
                s.fail(f"expected a pair [i, j], got {short(p)}", key)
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


def _health(r: Reader) -> HealthSettings:
    h = r.sub("health")
    out = HealthSettings(max_error_m=h.number("max_error_m", None, positive=True),
                         max_spread_m=h.number("max_spread_m", None, positive=True))
    h.finish()
    return out


def _safety(r: Reader) -> SafetySettings:
    c = r.sub("safety")
    d = SafetySettings()
    out = SafetySettings(enabled=c.boolean("enabled", d.enabled), hear=c.string("hear", d.hear, SAFETY_HEAR),
                         near_m=c.number("near_m", d.near_m, positive=True),
                         radius_m=c.number("radius_m", d.radius_m, positive=True),
                         gamma=c.number("gamma", d.gamma, positive=True),
                         accel_share=c.number("accel_share", d.accel_share, positive=True),
                         lag_margin_m=c.number("lag_margin_m", d.lag_margin_m, nonneg=True),
                         ghost_s=c.number("ghost_s", d.ghost_s, nonneg=True))
    if out.accel_share > 1.0:
        c.fail("must be <= 1 (share of the vehicle's acceleration limits)", "accel_share")
    c.finish()
    return out


def _consensus(r: Reader, graph: FormationGraph, dt: float,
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
    weight = None if raw_w == "auto" else check_number(cons, "rate_self_weight", raw_w, nonneg=True)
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
    r = Reader(source, data)
    name = r.string("name")
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}", name) or ".." in name:
        # it names folders (compare writes runs/<name>/...): no path may lead out of them
        r.fail(f"{short(name)}: letters, digits, '.', '_' and '-' only (it names the run folder)", "name")
    vehicle = read_vehicle(r, scenario_dir)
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
    reference = _reference(r, duration, vehicle, formation)
    sim = r.sub("sim")
    substeps = sim.integer("substeps", 4)
    sim.finish()
    law, kappa, stability, unstable_ok = _consensus(r, graph, dt, allow_unstable)
    ref_ctrl = _ref_ctrl(r)
    scoring = _scoring(r, formation.shape[0])
    health = _health(r)
    safety = _safety(r)
    r.raw("tuned", None)  # resolved by load_scenario
    r.finish()
    return Scenario(name, source, vehicle, duration, dt, formation, graph, reference,
                    substeps, law, kappa, ref_ctrl, scoring, stability.weight, stability, unstable_ok,
                    health=health, safety=safety)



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
        "safety": {"enabled": s.safety.enabled, "hear": s.safety.hear, "near_m": s.safety.near_m,
                   "radius_m": s.safety.radius_m,
                   "gamma": s.safety.gamma, "accel_share": s.safety.accel_share,
                   "lag_margin_m": s.safety.lag_margin_m, "ghost_s": s.safety.ghost_s},
    }


def dump_scenario(s: Scenario, path: str | Path) -> Path:
    """Write scenario_to_dict(s) as YAML (the file a node or a bag carries)."""
    path = Path(path)
    path.write_text(yaml.safe_dump(scenario_to_dict(s), sort_keys=False))
    return path
