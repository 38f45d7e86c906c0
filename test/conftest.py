"""Shared fixtures: repository paths and scenario helpers."""

from __future__ import annotations

import contextlib
import json
import os
import signal
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"


@pytest.fixture
def paper_yaml() -> dict:
    return yaml.safe_load((CONFIG / "paper.yaml").read_text())


@pytest.fixture
def write_scenario(tmp_path):
    """Write a scenario mapping to a YAML file inside tmp_path and return its path."""

    def _write(data: dict, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    return _write


def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is gone for every purpose but its process-table entry
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def kill_strays(run_json: Path) -> list[int]:
    """SIGKILL every still-running process a run directory records; returns their pids."""
    if not run_json.exists():
        return []
    strays = [p for p in json.loads(run_json.read_text())["pids"].values() if alive(p)]
    for p in strays:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p, signal.SIGKILL)
    return strays


@pytest.fixture
def no_strays(tmp_path):
    """Yield a bag path; afterwards assert no process of the run is left (and kill any)."""
    bag = tmp_path / "bag"
    yield bag
    strays = kill_strays(bag.with_name("bag.run") / "run.json")
    assert not strays, f"processes left running: {strays}"
