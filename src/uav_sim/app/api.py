"""The launcher's public API: check, run, start, stop and wait for missions from a script.

    from uav_sim.app import MissionOptions, start

    mission = start(MissionOptions("config/paper.yaml", mode="lockstep", bag="runs/x"))
    record = mission.wait()            # a RunRecord
    print(record.metrics["J_total"])

Every option is checked, and the scenario loaded, before anything is touched (ConfigError);
`run` flies in the calling thread, `start` in a background thread; `run_parallel` flies
several at once, each graph mission on its own free ROS_DOMAIN_ID. The `uav-formation` CLI is
one client of this module.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from pathlib import Path

from uav_sim.app.bags import check_bag, prepare_bag
from uav_sim.app.checks import MissionPlan, check
from uav_sim.app.record import RunRecord
from uav_sim.config.options import MissionOptions
from uav_sim.config.scenario import ConfigError


def _plan(mission: MissionOptions | MissionPlan) -> MissionPlan:
    return mission if isinstance(mission, MissionPlan) else check(mission)


def _fly(plan: MissionPlan, cancel: threading.Event | None = None) -> RunRecord:
    """A checked mission whose bag was prepared: the engine, or the graph."""
    if not plan.options.mode.graph:
        from uav_sim.app.inproc import inproc_record

        return inproc_record(plan.options, plan.scenario, plan.tuned_used)
    from uav_sim.app.graph import run_graph

    return run_graph(plan, cancel)


def run(mission: MissionOptions | MissionPlan) -> RunRecord:
    """Fly one mission in this thread and return its record.

    A graph mission's bag may not exist, unless options.overwrite and it is a previous run's
    (ConfigError). Raises MissionError if the mission fails (a node crashed, it stalled);
    in the main thread, SIGTERM stops it like Ctrl-C (KeyboardInterrupt, the bag closed).
    """
    plan = _plan(mission)
    if plan.options.mode.graph:
        prepare_bag(plan.options.bag, plan.options.overwrite)
    return _fly(plan)


class RunningMission:
    """A mission flying in a background thread (start()): wait for it, or stop it."""

    def __init__(self, plan: MissionPlan):
        self.plan = plan
        self._cancel = threading.Event()
        self._record: RunRecord | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._main, name=f"mission {plan.options.variant}", daemon=True)
        self._thread.start()

    def _main(self) -> None:
        try:
            self._record = _fly(self.plan, self._cancel)
        except BaseException as exc:  # handed to wait(), in the caller's thread
            self._error = exc

    @property
    def options(self) -> MissionOptions:
        return self.plan.options

    @property
    def run_dir(self) -> Path | None:
        """A graph mission's run directory (run.json names its domain once its processes started)."""
        from uav_sim.app.bags import run_directory

        return run_directory(self.options.bag) if self.options.mode.graph else None

    def done(self) -> bool:
        """Whether the mission ended (with a record, an error, or stopped)."""
        return not self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> RunRecord:
        """Wait for the end; the record. TimeoutError if it is still flying after `timeout`
        seconds (it goes on); the mission's own error (MissionError, ConfigError) if it failed."""
        try:
            self._thread.join(timeout)
        except KeyboardInterrupt:  # Ctrl-C in the waiting script: stop the mission too
            self.stop()
            raise
        if self._thread.is_alive():
            raise TimeoutError(f"mission {self.options.variant} still flying after {timeout} s")
        if self._error is not None:
            raise self._error
        return self._record

    @property
    def record(self) -> RunRecord:
        """The record of a mission that ended (wait() without waiting)."""
        return self.wait(0)

    def stop(self, timeout: float | None = 60.0) -> None:
        """Stop a graph mission: every process is stopped and its bag closed; wait() then raises
        MissionStopped. An in-process run cannot be interrupted: it ends in seconds, and stop()
        waits for it (its record stays available)."""
        self._cancel.set()
        self._thread.join(timeout)


def start(mission: MissionOptions | MissionPlan) -> RunningMission:
    """Check a mission, prepare its bag, and fly it in a background thread."""
    plan = _plan(mission)
    if plan.options.mode.graph:
        prepare_bag(plan.options.bag, plan.options.overwrite)
    return RunningMission(plan)


def run_parallel(missions: Sequence[MissionOptions | MissionPlan]) -> list[RunRecord]:
    """Fly several missions at once and return their records in order.

    Each is checked and its bag prepared before any starts; graph missions without a domain
    each take a free ROS_DOMAIN_ID (domain_coordinator), so they never hear each other. The
    first failure is raised once every mission has ended (the others are stopped).
    """
    plans = [_plan(m) for m in missions]
    graph = [p.options for p in plans if p.options.mode.graph]
    bags = [str(Path(o.bag).resolve()) for o in graph]
    if len(set(bags)) < len(bags):
        raise ConfigError("--bag", "", "two missions would record the same bag")
    domains = [o.domain for o in graph if o.domain is not None]
    if len(set(domains)) < len(domains):
        raise ConfigError("--domain", "", "two missions on the same ROS_DOMAIN_ID would hear each other")
    for o in graph:
        check_bag(o.bag, o.overwrite)
    running = [start(p) for p in plans]
    records, error = [], None
    for m in running:
        try:
            records.append(m.wait())
        except Exception as exc:
            error = error or exc
            for other in running:
                other.stop(timeout=0)
    if error is not None:
        raise error
    return records
