"""Scores of a recorded mission: the metrics of uav_sim.analysis.metrics over what the bag holds."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from uav_sim.analysis.metrics import score_scenario
from uav_sim.config.scenario import Scenario
from uav_sim.records.bagio import BagError, BagRecord, bag_health, read_bag


def score_bag(bag: str | Path, lost: set[int] | None = None) -> dict:
    """score_record of a bag read with read_bag (lost None: the UAVs its recorder marked in gaps.yaml)."""
    return score_record(read_bag(bag, lost))


def score_record(r: BagRecord) -> dict:
    """The metrics of uav_sim.analysis.metrics for a recorded mission, over the UAVs that flew every
    step (min_separation_m over every UAV while it flew), and its health (bag_health) under "health",
    the messages read_bag rejected (topic -> reason -> count) under "bag_rejected", and the UAVs
    scored apart with the steps each did not publish under "gaps" (node -> [[first, last], ...])."""
    lost = set(r.lost)
    if not lost:
        out = score_scenario(r.scenario, r.t, r.pos, r.r_d, r.xi_r, r.xi_c, r.dxi_c, r.ddxi_c, r.qp_status)
    else:
        s, keep = survivors(r.scenario, lost)
        if not keep:
            raise BagError(f"every UAV has a gap ({', '.join(sorted(r.gaps)) or 'all lost'}): no formation "
                           "flew every step to score")
        out = score_scenario(s, r.t, r.pos[:, keep], r.r_d[:, keep], r.xi_r, r.xi_c, r.dxi_c, r.ddxi_c, r.qp_status,
                             everyone=r.pos)
    # every UAV's own error at the end (NaN for one that did not fly to the end): how a
    # respawned UAV came back, which the formation metrics above leave out
    out["final_task_error_per_uav_m"] = np.linalg.norm(r.pos[-1] - r.r_d[-1], axis=1).tolist()
    out["health"] = bag_health(r, lost)
    out["bag_rejected"] = r.rejected
    out["scored_uavs"] = r.scenario.n - len(lost)
    out["gaps"] = {node: [list(g) for g in ranges] for node, ranges in sorted(r.gaps.items())}
    return out


def survivors(s: Scenario, lost: set[int]) -> tuple[Scenario, list[int]]:
    """The scenario as the UAVs that flew to the end see it (formation, scoring pairs)."""
    keep = [i for i in range(s.n) if i not in lost]
    new_index = {old: new for new, old in enumerate(keep)}
    sc = s.scoring
    pairs = None
    if sc.adjacent_pairs:
        pairs = tuple((new_index[a], new_index[b]) for a, b in sc.adjacent_pairs if a in new_index and b in new_index)
    return replace(s, formation=s.formation[keep], scoring=replace(sc, adjacent_pairs=pairs or None)), keep
