"""Run a mission in this process: the engine (uav_sim.engine.inproc), scored like a bag."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from uav_sim.app.record import RunRecord, metric_keys
from uav_sim.config.options import MissionOptions, Mode

if TYPE_CHECKING:
    from uav_sim.config.scenario import Scenario


def inproc_record(options: MissionOptions, scenario: Scenario | None = None,
                  tuned_used: Path | None = None) -> RunRecord:
    """Fly options.variant in process and score it. scenario / tuned_used: what
    load_variant made of the options already (loaded here when None)."""
    from uav_sim.analysis.metrics import score_trajectory
    from uav_sim.config.variants import load_variant
    from uav_sim.core.health import record_fields
    from uav_sim.engine.inproc import run

    if scenario is None:
        scenario, tuned_used = load_variant(options.config, options.variant, list(options.overrides), options.tuned)
    traj = run(scenario, options.variant)
    metrics = score_trajectory(traj)
    return RunRecord(variant=options.variant, mode=Mode.INPROC, scenario=scenario.name, n_uavs=scenario.n,
                     steps=scenario.steps, wall_s=traj.wall_s, tuned=str(tuned_used) if tuned_used else None,
                     metrics={k: metrics[k] for k in metric_keys()}, **record_fields(traj.health))


def run_inproc(config: str | Path, variant: str, overrides: list[str], tuned: str | None) -> dict[str, Any]:
    """Run one variant in process; its record as a dict (RunRecord.to_dict: metrics and run facts)."""
    return inproc_record(MissionOptions(config, variant, overrides=tuple(overrides), tuned=tuned)).to_dict()
