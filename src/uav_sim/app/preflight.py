"""What a user needs to know before flying a scenario (`uav-formation check CONFIG`).

- the consensus law's spectral radius and margin at its kappa and dt, and the own-rate
  weight in use (uav_consensus.stability);
- the vehicle's acceleration authority per axis, and what the reference may use of it;
- the uncorrected manoeuvre's peak demand at the formation's extreme points (the 8
  vertices of its bounding box, rotated with the frame, drag at their speed) against the
  limits;
- whether the reference controller has to slow the reference, and by how much: the
  virtual leader flown alone with the converged box (no UAVs needed, a fraction of a
  second), its lag behind the desired reference and the steps it slowed.
Pure numpy; the leader is the one the engine and the ROS node run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_consensus.maxdist import global_zeta
from uav_reference_ctrl.accel_model import extreme_points, point_accelerations
from uav_reference_ctrl.qp import STATUS_INACTIVE, STATUS_SLOWED, governor_failed
from uav_sim.config.scenario import Scenario
from uav_sim.config.vehicle_params import limits_at
from uav_sim.core.agents import LeaderAgent

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Preflight:
    """The figures `check` prints (see the module docstring)."""

    spectral_radius: float
    plain_spectral_radius: float
    rate_self_weight: float
    weight_auto: bool
    authority_up: np.ndarray  # (3,) a_pos at rest, m/s^2
    authority_down: np.ndarray  # (3,) -a_neg at rest
    usable_fraction: float  # 1 - limit_margin
    peak_demand: np.ndarray  # (3,) largest |a| any extreme point needs on each axis, uncorrected
    demand_ratio: np.ndarray  # (3,) peak demand / authority in that direction
    demand_over_s: float  # time the uncorrected demand is outside the limits
    governor: str | None  # None: no reference controller in this variant
    corrected_steps: int  # steps the QP or the governor changed the PD's command
    slowed_steps: int
    failed_steps: int
    max_lag_m: float  # largest |r_r - r_c| of the frame origin
    max_lag_rad: float  # largest Euler-angle lag
    final_lag_m: float

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    @property
    def needs_slowing(self) -> bool:
        return self.demand_over_s > 0.0


def _demand(s: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Peak |a| per axis of the uncorrected reference at the extreme points, the ratio to the
    authority in the direction needed, and the time outside the limits."""
    t = np.arange(s.steps + 1) * s.dt
    xi, dxi, ddxi = s.reference.sample(t)
    pts = extreme_points(global_zeta(s.formation), "box8")
    up, down = limits_at(np.zeros(3), s.vehicle)
    peak, ratio = np.zeros(3), np.zeros(3)
    over = 0
    for k in range(s.steps):
        acc, vel = point_accelerations(xi[k], dxi[k], ddxi[k], pts)
        a_pos, a_neg = limits_at(vel, s.vehicle)
        over += bool(np.any((acc > a_pos + 1e-9) | (acc < a_neg - 1e-9)))
        peak = np.maximum(peak, np.abs(acc).max(axis=0))
        ratio = np.maximum(ratio, np.maximum(acc / up, acc / down).max(axis=0))
    return peak, ratio, up, over * s.dt


def preflight(s: Scenario) -> Preflight:
    """Every figure of the check for one loaded scenario (its variant already applied)."""
    st = s.stability
    peak, ratio, up, over_s = _demand(s)
    _, down = limits_at(np.zeros(3), s.vehicle)
    governor = s.ref_ctrl.governor if s.ref_ctrl.enabled else None
    corrected = slowed = failed = 0
    lag_m = lag_rad = final_m = 0.0
    if governor is not None:
        leader = LeaderAgent(s.reference, s.ref_ctrl, s.vehicle.packed(), s.dt, s.steps)
        zeta = global_zeta(s.formation)[None, :]
        rows = np.zeros(1, dtype=np.int64)
        for k in range(1, s.steps + 1):
            out = leader.step(k, zeta, rows)
            corrected += out.status != STATUS_INACTIVE and bool(np.any(out.c_a != 0.0))
            slowed += out.status == STATUS_SLOWED
            failed += bool(governor_failed(out.status))
            lag = np.abs(leader.xi_r[k] - out.xi_c)
            lag_m, lag_rad = max(lag_m, float(np.linalg.norm(lag[:3]))), max(lag_rad, float(lag[3:].max()))
        final_m = float(np.linalg.norm(leader.xi_r[-1, :3] - leader.xi_c[:3]))
    return Preflight(st.spectral_radius, st.plain_spectral_radius, st.weight, st.auto, up, -down,
                     1.0 - s.ref_ctrl.limit_margin, peak, ratio, over_s, governor, corrected, slowed, failed,
                     lag_m, lag_rad, final_m)


def format_preflight(s: Scenario, variant: str, f: Preflight) -> list[str]:
    """The lines `uav-formation check` prints."""
    weight = (f"auto = {f.rate_self_weight:g}" if f.weight_auto else f"{f.rate_self_weight:g}")
    lines = [
        f"{s.source}: {s.name}, {s.n} UAVs, vehicle {s.vehicle.name}, {s.duration:g} s at dt {s.dt:g} s, "
        f"variant {variant}",
        f"consensus ({s.law}, kappa {s.kappa:g}): spectral radius {f.spectral_radius:.4f}, margin "
        f"{1 - f.spectral_radius:.4f} a step, rate_self_weight {weight} (the paper's law: "
        f"{f.plain_spectral_radius:.4f})" + ("" if f.stable else "  DIVERGES"),
        "authority at rest, m/s^2 (up / down): " + ", ".join(
            f"{a} +{u:.3g} / -{d:.3g}" for a, u, d in zip(AXES, f.authority_up, f.authority_down, strict=True))
        + f"; the reference may use {100 * f.usable_fraction:.0f} % of it",
        "uncorrected demand at the extreme points, peak m/s^2 (times the authority): " + ", ".join(
            f"{a} {p:.3g} ({r:.2f}x)" for a, p, r in zip(AXES, f.peak_demand, f.demand_ratio, strict=True))
        + (f"; outside the limits for {f.demand_over_s:.2f} s" if f.needs_slowing else "; within the limits"),
    ]
    if f.governor is None:
        lines.append("reference controller: off in this variant, the reference is flown as given"
                     + ("  (it asks for more than the vehicle has)" if f.needs_slowing else ""))
    else:
        verdict = ("the reference must be slowed" if f.needs_slowing or f.corrected_steps else
                   "the reference is flown as given")
        lines.append(f"reference controller (governor {f.governor}): {verdict}; corrected {f.corrected_steps} "
                     f"steps, slowed {f.slowed_steps}, failed {f.failed_steps}; lag behind the desired "
                     f"reference up to {f.max_lag_m:.3g} m and {f.max_lag_rad:.3g} rad, {f.final_lag_m:.3g} m "
                     "at the end")
    return lines
