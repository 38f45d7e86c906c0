"""The result of one mission: a typed RunRecord, and its dict form (`--json`, result.json).

The dict keeps the keys, the order and the values the record has always had, since scoring,
reports, tests and users' scripts read them:

- every run: variant, mode, scenario, n_uavs, steps, wall_s; a graph run then startup_s, bag
  and domain; then tuned, the metrics (analysis.metrics.METRIC_KEYS), healthy and health;
- a graph run then recorded_pct and cpu_ms_per_step (per process); realtime adds
  missed_periods_pct and the input latency;
  killed_in_teardown, the delay, the measured loss and the faults appear when they happened;
- a partial run (this host ran part of the graph, another scores the bag) keeps only
  variant, mode, scenario, part, wall_s, startup_s, domain, steps, healthy and health.

result.json holds the dict with non-finite numbers as null, plus the evidence (recorded_vs_sent,
the nodes' reports, the fault events).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from uav_sim.config.options import Mode

_GRAPH_KEYS = ("startup_s", "bag", "domain")
_REALTIME_KEYS = ("missed_periods_pct", "latency_p50_ms", "latency_p99_ms")
_LOSS_KEYS = ("loss_pct", "radio_packets", "radio_dropped_pct")
_FAULT_KEYS = ("faults", "dropped", "killed", "scored_uavs")
_PARTIAL_KEYS = ("variant", "mode", "scenario", "part", "wall_s", "startup_s", "domain", "steps", "healthy",
                 "health")
_EVIDENCE = {"delivery": "recorded_vs_sent", "reports": "reports", "fault_events": "fault_events"}


def metric_keys() -> tuple[str, ...]:
    """analysis.metrics.METRIC_KEYS, imported when needed (the analysis package loads pandas)."""
    from uav_sim.analysis.metrics import METRIC_KEYS

    return METRIC_KEYS


def json_value(v: Any) -> Any:
    """A non-finite float as None (JSON has no NaN); anything else as it is."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


@dataclass
class RunRecord:
    """One run's facts, metrics and health. Fields left None are absent from the dict form."""

    variant: str
    mode: Mode
    scenario: str
    steps: int
    wall_s: float | None
    healthy: bool
    health: str
    n_uavs: int | None = None  # None only in a partial run
    tuned: str | None = None  # the tuned-parameter file used (variant proposed)
    metrics: dict[str, Any] = field(default_factory=dict)  # METRIC_KEYS -> value; empty in a partial run
    startup_s: float | None = None
    bag: str | None = None
    domain: int | None = None
    part: list[str] | None = None  # a partial run: this host's node names
    recorded_pct: float | None = None  # messages the recorder holds, of those the nodes sent
    # process (its nodes, "+"-joined) -> CPU ms a mission step, from the start to its last step
    cpu_ms_per_step: dict[str, float] | None = None
    missed_periods_pct: float | None = None  # realtime
    latency_p50_ms: float | None = None  # realtime
    latency_p99_ms: float | None = None  # realtime
    killed_in_teardown: list[str] | None = None  # workers killed after every report was in
    delay_ms: float | None = None
    delay_emulated: str | None = None
    loss_pct: int | None = None  # the loss asked for; the next two are measured
    radio_packets: int | None = None
    radio_dropped_pct: float | None = None
    faults: list[str] | None = None  # "kill:uav_4@step 600"
    dropped: dict[str, int] | None = None  # lockstep: node -> the step the clock gave up on it
    killed: list[str] | None = None
    scored_uavs: int | None = None
    respawned: dict[str, dict[str, Any]] | None = None  # node -> rejoin_step, state_from_step, final error
    # realtime: node -> rejoin_step, final error of a node that rejoined after a pause instead of replaying
    rejoined_after_pause: dict[str, dict[str, Any]] | None = None
    gaps: dict[str, list[list[int]]] | None = None  # node -> [[first, last], ...] steps it did not publish
    # recorded messages the scoring did not read (records.bag_checks): topic -> reason -> count; not a failure
    bag_rejected: dict[str, dict[str, int]] | None = None
    # the evidence result.json carries besides the record (not compared, not in to_dict)
    delivery: dict[str, Any] | None = field(default=None, compare=False, repr=False)
    reports: list[dict[str, Any]] = field(default_factory=list, compare=False, repr=False)
    fault_events: list[dict[str, Any]] = field(default_factory=list, compare=False, repr=False)

    def __post_init__(self) -> None:
        self.mode = Mode(self.mode)

    @property
    def partial(self) -> bool:
        return self.part is not None

    def to_dict(self) -> dict[str, Any]:
        """The record as `run --json` prints it (before non-finite numbers become null)."""
        if self.partial:
            return {k: self._value(k) for k in _PARTIAL_KEYS}
        keys = ["variant", "mode", "scenario", "n_uavs", "steps", "wall_s"]
        if self.mode.graph:
            keys += _GRAPH_KEYS
        out = {k: self._value(k) for k in (*keys, "tuned")}
        out.update(self.metrics)
        out.update({"healthy": self.healthy, "health": self.health})
        if not self.mode.graph:
            return out
        keys = ["recorded_pct"] + (["cpu_ms_per_step"] if self.cpu_ms_per_step is not None else [])
        if self.mode is Mode.REALTIME:
            keys += _REALTIME_KEYS
        if self.killed_in_teardown is not None:
            keys.append("killed_in_teardown")
        if self.delay_ms:
            keys += ["delay_ms", "delay_emulated"]
        if self.radio_packets is not None:
            keys += _LOSS_KEYS
        if self.faults is not None:
            keys += _FAULT_KEYS
        keys += [k for k in ("respawned", "rejoined_after_pause", "gaps") if getattr(self, k) is not None]
        if self.bag_rejected is not None:
            keys.append("bag_rejected")
        out.update({k: self._value(k) for k in keys})
        return out

    def to_json(self) -> dict[str, Any]:
        """to_dict with non-finite numbers as None: what `--json` prints."""
        return {k: json_value(v) for k, v in self.to_dict().items()}

    def result_json(self) -> dict[str, Any]:
        """What result.json in the run directory holds: the record and its evidence."""
        if self.partial:  # the part with the recorder has the rest
            return self.to_dict() | {"reports": self.reports}
        return self.to_json() | {"recorded_vs_sent": self.delivery, "reports": self.reports,
                                 "fault_events": self.fault_events}

    def write(self, run_dir: str | Path) -> Path:
        """Write result.json into the run directory; returns its path."""
        path = Path(run_dir) / "result.json"
        path.write_text(json.dumps(self.result_json(), indent=2))
        return path

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunRecord:
        """A record from its dict form: to_dict(), `--json` output or a whole result.json."""
        names = {f.name for f in fields(cls)} - {"metrics", *_EVIDENCE}
        kwargs = {k: data[k] for k in names if k in data}
        kwargs["metrics"] = {k: data[k] for k in metric_keys() if k in data}
        for name, key in _EVIDENCE.items():
            if key in data:
                kwargs[name] = data[key]
        return cls(**kwargs)

    @classmethod
    def load(cls, path: str | Path) -> RunRecord:
        """A record from a result.json file (or a run directory holding one)."""
        path = Path(path)
        if path.is_dir():
            path = path / "result.json"
        return cls.from_dict(json.loads(path.read_text()))

    def _value(self, key: str) -> Any:
        value = getattr(self, key)
        return value.value if isinstance(value, Mode) else value
