"""Random scenarios for robustness testing: shape, graph, vehicle and a manoeuvre of chosen severity.

`draw_scenario(rng)` returns a scenario document (plain data, as YAML would load it, the
same form as uav_sim.config.generate.new_scenario) and a metadata mapping that says how it was
drawn. `draw_scenarios(seed, count)` draws many, deterministically from the seed; scenario
i comes from `np.random.default_rng([seed, i])`, so it does not depend on `count`.

What is drawn:

- n uniform in `sizes` (inclusive);
- a shape, spacing 0.8-1.5 m: line, circle, grid (uav_sim.config.generate), cloud (points in a box,
  each kept only when >= 0.8 x spacing from all kept so far), cube (3-D grid), sphere;
- a graph: tree (Euclidean MST), ring, near (each UAV linked to its k nearest, k = 1..3,
  then components joined by their shortest links), random (uav_sim.config.generate); 1-3 UAVs
  linked to the virtual leader;
- a vehicle preset, drones2024 or petit2016;
- a manoeuvre: a translation on a random 3-D direction (accelerate, cruise, decelerate to
  rest) plus a rotation about a random non-empty set of {roll, pitch, yaw} (accelerate then
  decelerate, optionally the same back), all from rest back to rest, at least 3 s before
  the end of a 12-20 s mission (dt 0.01 s). Its size is set by the demand ratio below.

Demand ratio (what `demand` asks for, and `metadata["demand_achieved"]` reports):

    D = max over k = 0..K, p, c of |a_{p,c}(k dt)| / A_c

with a_p = point_accelerations(xi_r, xi_r', xi_r'', vertices) the acceleration of the 8
vertices p of the formation's bounding box (extreme_points(global_zeta(formation), "box8"),
rotated with the frame) under the *uncorrected* reference xi_r sampled at every step, c
one of the world components x, y, z, and A = limits_at(0, vehicle)[0] the drag-free
authority: A_x = g tan(theta_max), A_y = g tan(phi_max) / cos(theta_max) (the horizontal
authority, g tan(tilt)), A_z = f_max / m - g (the upward one, also used for downward
demand, which is the stricter choice). `demand_xyz` holds the ratio of each component
alone and `demand_axis` the worst one, which sets D. D <= 1: the reference controller has
nothing to correct; D = 5: the outermost UAVs would need five times what they have.

Consensus settings (consensus.rate_self_weight) are not written: the loader decides them.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from uav_consensus.maxdist import global_zeta
from uav_reference_ctrl.accel_model import extreme_points
from uav_reference_ctrl.trajectory import AccelSegment, ReferenceTrajectory
from uav_sim.config.draw_layout import GRAPHS, SHAPES, draw_formation, draw_graph
from uav_sim.config.scenario import parse_scenario
from uav_sim.config.vehicle_params import VehicleParams, limits_at

PRESETS = ("drones2024", "petit2016")
ROTATION_AXES = ("roll", "pitch", "yaw")
DT = 0.01
SPACING = (0.8, 1.5)  # m
MIN_SPACING = 0.6  # m, no two UAVs closer than this in any drawn formation
DURATION = (12.0, 20.0)  # s
SETTLE_S = 3.0  # s at rest at the end, at least
DEMAND = (0.5, 5.0)
MAX_PITCH = 1.35  # rad: keep the reference's pitch away from the Euler singularity at pi/2
MAX_ANGLE = math.pi  # rad, largest excursion of any Euler angle
_DEMAND_RTOL = 1e-4  # the scale search stops when D is this close (relative) to the request


@functools.cache
def preset_vehicle(preset: str) -> VehicleParams:
    """The VehicleParams of a preset, read through the scenario loader (as a run would)."""
    probe = {"name": "probe", "vehicle": preset, "duration": 1.0, "dt": DT, "formation": [[0, 0, 0]],
             "graph": {"edges": [], "leader": [1]}, "reference": {"start": [0] * 6, "accel": []}}
    return parse_scenario(probe, f"preset {preset}").vehicle


def authority(vehicle: VehicleParams) -> np.ndarray:
    """[A_x, A_y, A_z]: the drag-free acceleration authority (a_pos at rest) the demand ratio divides by."""
    return limits_at(np.zeros(3), vehicle)[0]


def box_vertices(form: np.ndarray) -> np.ndarray:
    """The 8 vertices of the formation's bounding box in the reference frame (the extreme points)."""
    return extreme_points(global_zeta(np.asarray(form, dtype=float)), "box8")


def vertex_accelerations(xi: np.ndarray, dxi: np.ndarray, ddxi: np.ndarray, d_rel: np.ndarray) -> np.ndarray:
    """(K, m, 3) accelerations of the points d_rel (rotated with the frame) along a sampled frame
    motion (K, 6) each: point_accelerations, vectorised over the samples (a draw evaluates it
    several times per scenario), written out per component.

    a = r_c'' + omega' x d + omega x (omega x d), d = R(delta) d_rel, omega = W delta',
    omega' = W delta'' + W' delta' (uav_consensus.frames, uav_reference_ctrl.accel_model).
    """
    sa, ca = np.sin(xi[:, 3:4]), np.cos(xi[:, 3:4])  # (K, 1): broadcast against the m points
    sb, cb = np.sin(xi[:, 4:5]), np.cos(xi[:, 4:5])
    sg, cg = np.sin(xi[:, 5:6]), np.cos(xi[:, 5:6])
    da, db, dg = dxi[:, 3:4], dxi[:, 4:5], dxi[:, 5:6]
    dda, ddb, ddg = ddxi[:, 3:4], ddxi[:, 4:5], ddxi[:, 5:6]
    px, py, pz = d_rel[:, 0], d_rel[:, 1], d_rel[:, 2]
    dx = cg * cb * px + (cg * sb * sa - sg * ca) * py + (cg * sb * ca + sg * sa) * pz
    dy = sg * cb * px + (sg * sb * sa + cg * ca) * py + (sg * sb * ca - cg * sa) * pz
    dz = -sb * px + cb * sa * py + cb * ca * pz
    # omega = W delta', W = [[cg cb, -sg, 0], [sg cb, cg, 0], [-sb, 0, 1]]
    wx, wy, wz = cg * cb * da - sg * db, sg * cb * da + cg * db, -sb * da + dg
    # omega' = W delta'' + W' delta'
    ax = cg * cb * dda - sg * ddb + (-sg * dg * cb - cg * sb * db) * da - cg * dg * db
    ay = sg * cb * dda + cg * ddb + (cg * dg * cb - sg * sb * db) * da - sg * dg * db
    az = -sb * dda + ddg - cb * db * da
    vx, vy, vz = wy * dz - wz * dy, wz * dx - wx * dz, wx * dy - wy * dx  # omega x d
    out = np.empty(dx.shape + (3,))
    out[..., 0] = ddxi[:, 0:1] + (ay * dz - az * dy) + (wy * vz - wz * vy)
    out[..., 1] = ddxi[:, 1:2] + (az * dx - ax * dz) + (wz * vx - wx * vz)
    out[..., 2] = ddxi[:, 2:3] + (ax * dy - ay * dx) + (wx * vy - wy * vx)
    return out


def demand_ratios(reference: ReferenceTrajectory, form: np.ndarray, vehicle: VehicleParams,
                  duration: float, dt: float = DT) -> np.ndarray:
    """Per-component demand ratios [D_x, D_y, D_z] of the uncorrected reference (module docstring);
    the demand ratio D is their max."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    xi, dxi, ddxi = reference.sample(t)
    acc = vertex_accelerations(xi, dxi, ddxi, box_vertices(form))
    return np.abs(acc).max(axis=(0, 1)) / authority(vehicle)


def _axis_radius(vertices: np.ndarray, axis: int) -> float:
    """Largest distance of a box vertex from a frame axis (0 x, 1 y, 2 z): the lever of that rotation."""
    others = [c for c in range(3) if c != axis]
    return float(np.linalg.norm(vertices[:, others], axis=1).max())


def _segments(plan: list[tuple[int, int, np.ndarray]], scale: float) -> list[AccelSegment]:
    return [AccelSegment(k0 * DT, k1 * DT, scale * acc) for k0, k1, acc in plan]


def _draw_motion(rng: np.random.Generator, vertices: np.ndarray, auth: np.ndarray, window: int) -> dict[str, Any]:
    """Timing (in steps, inside [0, window]) and unit-scale accelerations of a rest-to-rest manoeuvre.

    The common scale of the accelerations is set afterwards from the demand ratio.
    """
    share = float(rng.uniform(0.2, 0.8))  # translation's part of the demand, before scaling
    ta = int(rng.integers(100, 251))
    t0 = int(rng.integers(0, 101))
    cruise = int(rng.integers(0, window - t0 - 2 * ta + 1))
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    trans = np.zeros(6)
    trans[:3] = share * float(auth[:2].min()) * u
    # rotation about a random set of the axes about which the formation has a lever
    movable = [a for a in range(3) if _axis_radius(vertices, a) > 0.1]
    count = int(rng.integers(1, len(movable) + 1))
    axes = sorted(int(a) for a in rng.choice(movable, size=count, replace=False))
    rot = np.zeros(6)
    for a in axes:
        rot[3 + a] = rng.choice((-1.0, 1.0)) * rng.uniform(0.5, 1.0) / _axis_radius(vertices, a)
    rot *= (1 - share) * float(auth[:2].min()) / math.sqrt(len(axes))
    back = bool(rng.random() < 0.5)  # then rotate back to the start attitude
    pairs = 2 if back else 1
    tr = int(rng.integers(50, min(200, window // (2 * pairs)) + 1))
    gap = min(int(rng.integers(0, window - 2 * pairs * tr + 1)), 300) if back else 0
    r0 = int(rng.integers(0, window - 2 * pairs * tr - gap + 1))
    return {"t0": t0, "ta": ta, "cruise": cruise, "trans": trans, "r0": r0, "tr": tr, "gap": gap,
            "back": back, "rot": rot, "axes": axes, "dir": u, "share": share}


def _plan(m: dict[str, Any]) -> list[tuple[int, int, np.ndarray]]:
    """Segments (start step, end step, unit-scale accel) of a drawn motion: every accelerating
    segment has its decelerating twin of the same length, so the reference ends at rest."""
    t0, ta, t1 = m["t0"], m["ta"], m["t0"] + m["ta"] + m["cruise"]
    r0, tr, trans, rot = m["r0"], m["tr"], m["trans"], m["rot"]
    plan = [(t0, t0 + ta, trans), (t1, t1 + ta, -trans), (r0, r0 + tr, rot), (r0 + tr, r0 + 2 * tr, -rot)]
    if m["back"]:
        r1 = r0 + 2 * tr + m["gap"]
        plan += [(r1, r1 + tr, -rot), (r1 + tr, r1 + 2 * tr, rot)]
    return plan


def _solve_scale(plan: list, form: np.ndarray, vehicle: VehicleParams, target: float) -> float:
    """The factor on every segment's acceleration that makes the demand ratio `target`.

    D is continuous in the factor, 0 at 0 and unbounded above, so a bracket exists; regula falsi
    (Illinois) narrows it. From rest at 0, the sampled xi_r, xi_r', xi_r'' are linear in the
    factor, so the reference is sampled once; only the steps up to the end of the motion are
    sampled: at rest after it, every point's acceleration is 0.
    """
    until = max(k1 for _, k1, _ in plan) + 1
    unit = ReferenceTrajectory(np.zeros(6), _segments(plan, 1.0)).sample(np.arange(until + 1) * DT)
    vertices, auth = box_vertices(form), authority(vehicle)

    def f(scale: float) -> float:
        acc = vertex_accelerations(*(scale * x for x in unit), vertices)
        return float((np.abs(acc).max(axis=(0, 1)) / auth).max()) - target

    lo, hi, f_lo = 0.0, 1.0, -target
    f_hi = f(hi)
    while f_hi < 0:
        lo, f_lo, hi = hi, f_hi, 2 * hi
        f_hi = f(hi)
    side = 0
    for _ in range(100):
        mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo)
        f_mid = f(mid)
        if abs(f_mid) < _DEMAND_RTOL * target:
            return mid
        if f_mid < 0:
            lo, f_lo = mid, f_mid
            if side == -1:
                f_hi /= 2
            side = -1
        else:
            hi, f_hi = mid, f_mid
            if side == 1:
                f_lo /= 2
            side = 1
    return mid


def _angles_ok(plan: list, scale: float, duration: float) -> bool:
    t = np.arange(int(round(duration / DT)) + 1) * DT
    xi, _, _ = ReferenceTrajectory(np.zeros(6), _segments(plan, scale)).sample(t)
    return bool(np.abs(xi[:, 4]).max() <= MAX_PITCH and np.abs(xi[:, 3:]).max() <= MAX_ANGLE)


def draw_scenario(rng: np.random.Generator, sizes: tuple[int, int] = (4, 24),
                  demand: tuple[float, float] = DEMAND, *, shapes: tuple[str, ...] = SHAPES,
                  graphs: tuple[str, ...] = GRAPHS, presets: tuple[str, ...] = PRESETS,
                  name: str | None = None, seed: int | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """One random scenario: (document for parse_scenario, metadata of the draw).

    `demand` is the range the demand ratio is drawn from (uniform; a single value as (d, d));
    `seed` only goes into the metadata (the draw uses `rng`).
    """
    lo, hi = sizes
    if not 2 <= lo <= hi:
        raise ValueError(f"sizes must be 2 <= lo <= hi, got {sizes}")
    if not 0 < demand[0] <= demand[1]:
        raise ValueError(f"demand must be 0 < lo <= hi, got {demand}")
    n = int(rng.integers(lo, hi + 1))
    shape = str(rng.choice(shapes))
    kind = str(rng.choice(graphs))
    preset = str(rng.choice(presets))
    spacing = round(float(rng.uniform(*SPACING)), 3)
    target = float(rng.uniform(*demand))
    form = np.round(draw_formation(shape, n, spacing, rng), 6)
    gaps = np.linalg.norm(form[:, None] - form[None], axis=2)[~np.eye(n, dtype=bool)]
    if gaps.min() < MIN_SPACING:  # no shape should do this at spacing >= 0.8 m: a bug, not a draw
        raise RuntimeError(f"{shape}{n} at spacing {spacing}: two UAVs {gaps.min():.3f} m apart")
    edges, leader, graph_info = draw_graph(form, kind, spacing, rng)
    vehicle = preset_vehicle(preset)
    vertices = box_vertices(form)

    duration = round(float(rng.uniform(*DURATION)), 1)
    settle = float(rng.uniform(SETTLE_S, SETTLE_S + 2.0))
    window = int(math.floor((duration - settle) / DT))
    motion = _draw_motion(rng, vertices, authority(vehicle), window)
    accel = _fit_accel(motion, form, vehicle, target, duration)
    doc = {
        "name": name or f"drawn-{shape}{n}-{kind}",
        "vehicle": preset,
        "duration": duration,
        "dt": DT,
        "formation": [[float(x) for x in p] for p in form],
        "graph": {"edges": [[a + 1, b + 1] for a, b in edges], "leader": [i + 1 for i in leader]},
        "reference": {"start": [0, 0, 0, 0, 0, 0], "accel": accel},
    }
    meta = {
        "seed": seed, "shape": shape, "graph": kind, "n": n, "preset": preset, "spacing": spacing,
        "leaders": len(leader), **graph_info, **_motion_meta(accel, motion, form, vehicle, target, duration),
    }
    return doc, meta


def _fit_accel(motion: dict[str, Any], form: np.ndarray, vehicle: VehicleParams, target: float,
               duration: float) -> list[list[Any]]:
    """The reference's acceleration segments [t_from, t_to, [6 values]], scaled to the demand ratio `target`.

    A small formation asked for much turns far: shorter, sharper rotations turn less for the same
    demand, so the rotation time `motion["tr"]` shrinks (in place) until the angles are within bounds.
    """
    plan = _plan(motion)
    scale = _solve_scale(plan, form, vehicle, target)
    while not _angles_ok(plan, scale, duration) and motion["tr"] > 30:
        motion["tr"] = max(30, int(round(0.8 * motion["tr"])))
        plan = _plan(motion)
        scale = _solve_scale(plan, form, vehicle, target)
    return [[round(k0 * DT, 2), round(k1 * DT, 2), [round(float(x), 6) for x in scale * acc]]
            for k0, k1, acc in plan]


def _motion_meta(accel: list[list[Any]], motion: dict[str, Any], form: np.ndarray, vehicle: VehicleParams,
                 target: float, duration: float) -> dict[str, Any]:
    """The draw's metadata about the reference motion: demand asked and achieved, axes, angles, end."""
    ref = ReferenceTrajectory(np.zeros(6), [AccelSegment(a, b, np.array(v)) for a, b, v in accel])
    ratios = demand_ratios(ref, form, vehicle, duration)
    t = np.arange(int(round(duration / DT)) + 1) * DT
    xi, dxi, _ = ref.sample(t)
    return {
        "demand": round(target, 4), "demand_achieved": round(float(ratios.max()), 4),
        "demand_xyz": [round(float(x), 4) for x in ratios], "demand_axis": "xyz"[int(np.argmax(ratios))],
        "axes": "+".join(ROTATION_AXES[a] for a in motion["axes"]), "rotate_back": motion["back"],
        "translation_dir": [round(float(x), 4) for x in motion["dir"]],
        "translation_share": round(motion["share"], 4),
        "max_angle_rad": round(float(np.abs(xi[:, 3:]).max()), 3),
        "motion_end_s": round(max(r[1] for r in accel), 2), "duration": duration,
        "final_speed": float(np.abs(dxi[-1]).max()),
    }


def draw_scenarios(seed: int, count: int, sizes: tuple[int, int] = (4, 24),
                   demand: tuple[float, float] = DEMAND, **kw: Any) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """`count` scenarios, scenario i from default_rng([seed, i]) and named rb<seed>-<i>-<shape><n>-<graph>."""
    out = []
    for i in range(count):
        doc, meta = draw_scenario(np.random.default_rng([seed, i]), sizes, demand, seed=seed, **kw)
        doc["name"] = f"rb{seed}-{i:04d}-{meta['shape']}{meta['n']}-{meta['graph']}"
        meta["index"] = i
        meta["name"] = doc["name"]
        out.append((doc, meta))
    return out
