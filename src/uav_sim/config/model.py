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
