"""Shared fixtures: repository paths and scenario helpers."""

from __future__ import annotations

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
