"""What a mission is asked to be: the typed options from a caller (the CLI, a script) to the launcher.

The enums are `str` enums, so a member equals its string (`Mode.LOCKSTEP == "lockstep"`), goes
into JSON as that string, and argparse choices, run.json and the nodes' parameters keep their
plain-string values. Nothing here imports ROS, numpy or the scenario reader: the worker processes
import this module too.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from enum import Enum
from pathlib import Path
from typing import Any


class _StrEnum(str, Enum):
    """A str enum whose str() and format() are its value on every Python version."""

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)


class Mode(_StrEnum):
    """How a mission runs: the in-process engine, or the ROS 2 node graph stepped by a clock or the wall."""

    INPROC = "inproc"
    LOCKSTEP = "lockstep"
    REALTIME = "realtime"

    @property
    def graph(self) -> bool:
        """Whether the mission runs as a ROS 2 node graph (and records a bag)."""
        return self is not Mode.INPROC


class Role(_StrEnum):
    """What a node of the mission graph does (core.plan's NodePlan.role, a report's "role")."""

    UAV = "uav"
    LEADER = "leader"
    CLOCK = "clock"
    RECORDER = "recorder"
    VIEW = "view"


class Layout(_StrEnum):
    """Node packing by name; a whole number K instead packs K UAV nodes into each process."""

    AUTO = "auto"  # ALL, or one process per node when faults, loss or a partial run need it
    ALL = "all"  # every node of the mission in one process (the fastest layout)


class Discovery(_StrEnum):
    LOCALHOST = "localhost"
    SUBNET = "subnet"


class Executor(_StrEnum):
    SINGLE = "single"  # rclpy's SingleThreadedExecutor
    EVENTS = "events"  # rclpy's EventsExecutor: steadier realtime periods


class Transport(_StrEnum):
    DEFAULT = "default"  # shared memory on one host, UDP between hosts
    UDP = "udp"  # every message crosses the network stack


_ENUMS = {"mode": Mode, "discovery": Discovery, "executor": Executor, "transport": Transport}
_TUPLES = ("overrides", "faults", "only", "roles")


@dataclass(frozen=True)
class MissionOptions:
    """One mission as asked for. Plain values are accepted where an enum is expected ("lockstep").

    Nothing is checked here: `uav_sim.app.check` checks every option against the scenario
    and names the CLI flag of a bad one (ConfigError). Fields follow the CLI's flags.
    """

    config: str | Path  # scenario YAML file (kept as a str)
    variant: str = "ref_pd"  # one of uav_sim.config.variants.VARIANTS
    mode: Mode = Mode.INPROC
    overrides: tuple[str, ...] = ()  # --set KEY.PATH=VALUE
    tuned: str | None = None  # tuned-parameter file for variant proposed
    bag: str | Path | None = None  # lockstep / realtime: the bag directory to record (kept as a str)
    overwrite: bool = False  # replace the bag of a previous run
    nodes_per_process: int | Layout | str = Layout.AUTO  # K, "all" or "auto"
    domain: int | None = None  # ROS_DOMAIN_ID; None: a free one
    discovery: Discovery = Discovery.LOCALHOST
    discovery_server: str | None = None  # HOST:PORT of a Fast DDS discovery server
    start_discovery_server: bool = False
    executor: Executor = Executor.EVENTS
    intra_process: bool = True  # all nodes in one process hand their messages over directly
    transport: Transport = Transport.DEFAULT
    bag_split_s: float = 2.0  # a new bag file every this many seconds of mission time
    faults: tuple[str, ...] = ()  # kill:NODE@T, pause:NODE@T+D
    respawn: bool = False  # restart every UAV a kill fault took down ...
    respawn_after_s: float = 1.0  # ... this much mission time after its kill
    delay_ms: float = 0.0  # emulated receive delay of every UAV and leader message
    loss_pct: int | None = None  # UDP packets dropped between UAV and leader processes (root)
    rt_priority: int | None = None  # SCHED_FIFO priority of the node processes
    node_timeout_s: float = 2.0  # lockstep: the clock drops a node silent this long
    only: tuple[str, ...] = ()  # a partial run: these nodes here ("uav_1,uav_2" allowed)
    force: bool = False  # fly a mission the CPU estimate refuses (uav_sim.ros.launch.layout.check_cpu)
    roles: tuple[str, ...] = ()  # a partial run: the nodes of these roles here
    namespace: str | None = None  # a ROS namespace for every node and topic of the mission (/fleet_a)

    def __post_init__(self) -> None:
        for name, enum in _ENUMS.items():
            object.__setattr__(self, name, enum(getattr(self, name)))
        for name in _TUPLES:
            value = getattr(self, name)
            object.__setattr__(self, name, (value,) if isinstance(value, str) else tuple(value or ()))
        object.__setattr__(self, "config", str(self.config))
        if self.bag is not None:
            object.__setattr__(self, "bag", str(self.bag))
        per = self.nodes_per_process
        if isinstance(per, str) and per in {m.value for m in Layout}:
            object.__setattr__(self, "nodes_per_process", Layout(per))
        elif isinstance(per, str) and per.isdigit():
            object.__setattr__(self, "nodes_per_process", int(per))

    def replace(self, **changes: Any) -> MissionOptions:
        """A copy with some fields changed (dataclasses.replace)."""
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: enums as their strings, tuples as lists."""
        out = asdict(self)
        for name in _TUPLES:
            out[name] = list(out[name])
        for name in (*_ENUMS, "nodes_per_process"):
            value = out[name]
            out[name] = value.value if isinstance(value, Enum) else value
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MissionOptions:
        """Inverse of to_dict; unknown keys are an error (TypeError names them)."""
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise TypeError(f"unknown mission options: {', '.join(sorted(unknown))}")
        return cls(**data)
