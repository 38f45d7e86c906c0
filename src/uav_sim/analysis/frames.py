"""Bags as tidy pandas DataFrames, for notebooks and the report.

    frames = load_bag("runs/paper-line6/ref_pd-lockstep")
    frames.uavs      # one row per (t, uav): true state, desired position, frame estimate, zeta
    frames.leader    # one row per t: xi_r, xi_c and its rates, c_a, QP status
    frames.accel     # one row per (t, point, axis): required acceleration and its limits
    frames.metrics   # the run's metrics (uav_sim.analysis.metrics, the same numbers `score` prints)
    frames.health    # did it fail? (uav_sim.core.health: healthy, reasons)
    frames.rejected  # recorded messages the nodes would not have used: topic -> reason -> count

Reads with the pure-Python rosbags reader, so it works without a ROS install.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from uav_msgs_py.topics import XI_NAMES, ZETA_NAMES
from uav_sim.analysis.metrics import required_accelerations
from uav_sim.config.scenario import Scenario
from uav_sim.core.health import Health
from uav_sim.records.bagio import BagRecord, read_bag

STATE_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi")
AXES = ("x", "y", "z")


@dataclass
class BagFrames:
    bag: Path
    scenario: Scenario
    uavs: pd.DataFrame
    leader: pd.DataFrame
    accel: pd.DataFrame
    metrics: dict
    health: Health
    rejected: dict[str, dict[str, int]] = field(default_factory=dict)  # BagRecord.rejected
    gaps: dict[str, list[tuple[int, int]]] = field(default_factory=dict)  # BagRecord.gaps: node -> steps absent

    @property
    def name(self) -> str:
        return self.bag.name


def uav_frame(r: BagRecord) -> pd.DataFrame:
    """Long-format per-UAV table (UAV ids 1-based, as in the scenario files)."""
    k1, n = r.state.shape[:2]
    cols: dict[str, np.ndarray] = {"t": np.repeat(r.t, n), "uav": np.tile(np.arange(1, n + 1), k1)}
    for j, name in enumerate(STATE_COLUMNS):
        cols[name] = r.state[:, :, j].ravel()
    for j, axis in enumerate(AXES):
        cols[f"{axis}_d"] = r.r_d[:, :, j].ravel()
    err = r.state[:, :, :3] - r.r_d
    cols["error"] = np.linalg.norm(err, axis=2).ravel()
    for j, name in enumerate(XI_NAMES):
        cols[f"xi_{name}"] = r.xi[:, :, j].ravel()
    for j, name in enumerate(ZETA_NAMES):
        cols[name] = r.zeta[:, :, j].ravel()
    return pd.DataFrame(cols)


def leader_frame(r: BagRecord) -> pd.DataFrame:
    cols: dict[str, np.ndarray] = {"t": r.t}
    for j, name in enumerate(XI_NAMES):
        cols[f"xi_r_{name}"] = r.xi_r[:, j]
        cols[f"xi_c_{name}"] = r.xi_c[:, j]
        cols[f"dxi_c_{name}"] = r.dxi_c[:, j]
        cols[f"ddxi_c_{name}"] = r.ddxi_c[:, j]
        cols[f"c_a_{name}"] = r.c_a[:, j]
    cols["qp_status"] = r.qp_status
    return pd.DataFrame(cols)


def accel_frame(r: BagRecord) -> pd.DataFrame:
    """Required accelerations of the 8 true extreme points against their limits (k = 1..K)."""
    s = r.scenario
    acc, a_pos, a_neg = required_accelerations(r.xi_c, r.dxi_c, r.ddxi_c, s.formation, s.vehicle.packed())
    steps, m, _ = acc.shape
    t = np.repeat(r.t[1:], m * 3)
    return pd.DataFrame({
        "t": t,
        "point": np.tile(np.repeat(np.arange(m), 3), steps),
        "axis": np.tile(np.array(AXES * m), steps),
        "required": acc.ravel(), "a_pos": a_pos.ravel(), "a_neg": a_neg.ravel(),
    })


def load_bag(bag: str | Path) -> BagFrames:
    """Every table of one bag (BagError with a one-line reason when it is unusable)."""
    from uav_sim.analysis.bag_score import score_record

    r = read_bag(bag)
    metrics = score_record(r)  # a fault's bag: over the UAVs that flew every step, as the run scored it
    return BagFrames(Path(bag), r.scenario, uav_frame(r), leader_frame(r), accel_frame(r), metrics,
                     metrics.pop("health"), r.rejected, r.gaps)


def _run_info(bag: Path) -> dict:
    """The run.json beside a bag (its run directory), {} without one or when unreadable."""
    import json

    info = Path(bag).with_name(Path(bag).name + ".run") / "run.json"
    try:
        data = json.loads(info.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def run_timing(bag: str | Path) -> dict:
    """What the run that recorded a bag measured of its own timing and nodes (result.json in its run
    directory): latency, missed periods (realtime), start-up, CPU a step, and per node what it
    rejected and the second publishers it saw. {} for a bag without a run directory."""
    import json

    try:
        r = json.loads((Path(bag).with_name(Path(bag).name + ".run") / "result.json").read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(r, dict):
        return {}
    cpu = r.get("cpu_ms_per_step") or {}
    reports = [x for x in r.get("reports") or [] if isinstance(x, dict)]
    return {"latency p50 (ms)": r.get("latency_p50_ms"), "latency p99 (ms)": r.get("latency_p99_ms"),
            "missed periods (%)": r.get("missed_periods_pct"), "start-up (s)": r.get("startup_s"),
            "max process CPU a step (ms)": max(cpu.values()) if cpu else None,
            "rejected by the nodes": sum(sum((x.get("rejected") or {}).values()) for x in reports),
            "second publishers seen": sorted({t for x in reports for t in (x.get("extra_publishers") or {})})}


def variant_of(bag: Path) -> str:
    """The variant a run recorded (run.json beside the bag), else the bag's name."""
    return str(_run_info(bag).get("variant", Path(bag).name))


def mode_of(bag: Path) -> str | None:
    """The mode a run recorded (lockstep, realtime), None without its run.json."""
    mode = _run_info(bag).get("mode")
    return str(mode) if mode is not None else None
