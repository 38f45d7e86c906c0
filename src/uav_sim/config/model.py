"""The validated scenario: the dataclasses every layer reads, and the one error type of config files."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_consensus.graph import FormationGraph
from uav_consensus.stability import ConsensusStability
from uav_reference_ctrl.leader import ReferenceCtrlSettings
from uav_reference_ctrl.trajectory import ReferenceTrajectory
from uav_sim.config.vehicle_params import VehicleParams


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


SAFETY_HEAR = ("all", "near", "neighbours")


@dataclass(frozen=True)
class SafetySettings:
    """The safety filter (uav_consensus.safety; DESIGN.md "Safety filter"): barrier certificates
    on the positions in the heard UAVs' /uav_j/state."""

    enabled: bool = True  # false: the ablation (the paper's stack without it)
    # near (default): its graph neighbours and the UAVs within near_m of it in the formation;
    # neighbours: the graph neighbours only; all: every other UAV (a state topic each: costly in realtime)
    hear: str = "near"
    near_m: float = 1.2  # hear near: formation offsets this close are heard (4 radii of 0.3 m)
    radius_m: float = 0.3  # Ds before inflation: the 0.2 m floor plus the discrete-time and lag slack
    gamma: float = 100.0  # class-K gain of h' >= -gamma h^3: inactive beyond ~0.5 m (DESIGN.md)
    accel_share: float = 0.8  # share of the vehicle's acceleration limits the filter may use
    lag_margin_m: float = 0.05  # added to Ds: how far the attitude lag carries a UAV past a command
    ghost_s: float = 2.0  # a silent UAV stays an obstacle at rest at its last position this long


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
    safety: SafetySettings = SafetySettings()  # safety: the collision-avoidance filter

    @property
    def n(self) -> int:
        return self.formation.shape[0]

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))
