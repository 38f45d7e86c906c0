"""Run a mission in process or as a ROS 2 graph, from typed options to a typed record.

The public API for scripts (docs/api.md); the `uav-formation` CLI is one of its clients:

- MissionOptions, Mode, Layout, ...: what a mission is asked to be (uav_sim.config.options);
- check(options) -> MissionPlan: every option checked, the scenario loaded (ConfigError);
- run(options) -> RunRecord, in this thread; start(options) -> RunningMission, in the
  background, with wait(), stop() and record; run_parallel([...]) -> [RunRecord];
- RunRecord: the result, to_dict() as `--json` prints it, RunRecord.load(run_dir).

Modules: record (pure); checks and bags; inproc (the engine); graph (the node
graph, through uav_sim.ros.launch); api. The names below are imported on first use, so that
importing the package stays cheap.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what type checkers and editors see; at run time, __getattr__ below
    from uav_sim.app.api import RunningMission, run, run_parallel, start
    from uav_sim.app.checks import MissionPlan, check
    from uav_sim.app.record import RunRecord
    from uav_sim.config.options import Discovery, Executor, Layout, MissionOptions, Mode, Role, Transport
    from uav_sim.config.scenario import ConfigError
    from uav_sim.ros.launch.orchestrator import MissionError, MissionStopped

_EXPORTS = {
    "run": "api", "start": "api", "run_parallel": "api", "RunningMission": "api",
    "check": "checks", "MissionPlan": "checks",
    "RunRecord": "record",
}
_OPTIONS = ("MissionOptions", "Mode", "Layout", "Role", "Discovery", "Executor", "Transport")
_ELSEWHERE = {**dict.fromkeys(_OPTIONS, "uav_sim.config.options"), "ConfigError": "uav_sim.config.scenario",
              "MissionError": "uav_sim.ros.launch.orchestrator", "MissionStopped": "uav_sim.ros.launch.orchestrator"}

__all__ = ["ConfigError", "Discovery", "Executor", "Layout", "MissionError", "MissionOptions", "MissionPlan",
           "MissionStopped", "Mode", "Role", "RunRecord", "RunningMission", "Transport", "check", "run",
           "run_parallel", "start"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(f"uav_sim.app.{_EXPORTS[name]}"), name)
    if name in _ELSEWHERE:
        return getattr(import_module(_ELSEWHERE[name]), name)
    raise AttributeError(f"module 'uav_sim.app' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
