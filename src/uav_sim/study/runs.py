"""One run of a study, in a worker: fly the planned (parsed) scenario with the in-process engine, score it.

The row it returns is the run's line of the table: the planned columns (scenario, variant, seed,
every parameter), every metric of uav_sim.analysis.metrics.METRIC_KEYS, the run's health
(uav_sim.core.health), its status and its wall time. A run never raises: what goes wrong is a
row with status `error` and the message, so one bad run does not end a study.
"""

from __future__ import annotations

import contextlib
import io
import time
import warnings
from typing import Any

import numpy as np

from uav_sim.analysis.metrics import METRIC_KEYS, score_trajectory
from uav_sim.core.health import record_fields
from uav_sim.engine.inproc import run
from uav_sim.study.plan import Task

STATUSES = ("ok", "unhealthy", "error", "lost")  # lost: the worker died or left; run again on resume
OUTCOME_COLUMNS = ("healthy", "health", "status", "error", "wall_s")


def plain(v: Any) -> Any:
    """A metric as plain Python (numpy scalars do not go into JSON)."""
    return v.item() if isinstance(v, np.generic) else v


def empty_row(task: Task, status: str, error: str | None) -> dict[str, Any]:
    """The row of a run that has no metrics (status error or lost)."""
    return {"run_id": task.run_id, **task.columns, **dict.fromkeys(METRIC_KEYS), "healthy": None, "health": None,
            "status": status, "error": error, "wall_s": None}


def _message(exc: BaseException) -> str:
    return (f"{type(exc).__name__}: {exc}".splitlines() or [type(exc).__name__])[0][:300]


def run_task(task: Task) -> dict[str, Any]:
    """Fly and score one planned run; its row (module docstring)."""
    t0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings(), \
                contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            warnings.simplefilter("ignore")
            traj = run(task.scenario, task.variant)
            metrics = score_trajectory(traj)
    except Exception as exc:  # a run that fails is a row of the table, not the end of the study
        row = empty_row(task, "error", _message(exc))
    else:
        fields = record_fields(traj.health)
        row = {"run_id": task.run_id, **task.columns, **{k: plain(metrics[k]) for k in METRIC_KEYS}, **fields,
               "status": "ok" if fields["healthy"] else "unhealthy", "error": None}
    row["wall_s"] = round(time.perf_counter() - t0, 4)
    return row


def lost_row(task: Task, exc: BaseException) -> dict[str, Any]:
    """The row of a run whose worker failed it (the executor's on_error): run again by the next sweep."""
    return empty_row(task, "lost", _message(exc))

