"""The project installs as a package: a wheel, in a fresh venv outside the checkout, flies paper.yaml.

What this guards: everything the code reads at run time (vehicle presets, the Fast DDS
profile) ships as package data and is found through importlib.resources, not relative to
a checkout; the console script works; the in-process engine needs no ROS wheels (the venv
gets the base dependencies only, not the `ros` extra).

Cost: about 40 CPU-seconds (build, install of the pinned dependencies by the pip of the
project's venv without compiling bytecode, two short flights). The installed flight runs
with NUMBA_DISABLE_JIT=1: a fresh install has no numba cache and compiling every kernel
would double the cost; the compiled path is what the rest of the suite runs, and the
metrics are compared with the checkout's compiled run of the same mission.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import CLI, PAPER, ROOT
from uav_sim.analysis.metrics import METRIC_KEYS

FLIGHT = ["run", "--config", str(PAPER), "--mode", "inproc", "--variant", "ref_pd", "--set", "duration=2.0", "--json"]
PACKAGES = ("uav_sim", "uav_consensus", "uav_reference_ctrl", "uav_msgs_py")

pytestmark = pytest.mark.slow


def _clean_env(**extra: str) -> dict[str, str]:
    """The environment without anything that would put the checkout on sys.path."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(extra)
    return env


def _run(cmd: list[str], cwd: Path, timeout: float, **env: str) -> subprocess.CompletedProcess:
    out = subprocess.run(cmd, cwd=cwd, env=_clean_env(**env), capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{cmd[:4]} exited {out.returncode}:\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}"
    return out


def build_wheel(tmp_path: Path) -> Path:
    """`pip wheel --no-deps` of a copy of the sources (the build leaves nothing in the checkout)."""
    src = tmp_path / "source"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "src", src / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "*.nb?"))
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "--wheel-dir", str(dist), str(src)],
         cwd=tmp_path, timeout=300)
    (wheel,) = dist.glob("uav_formation-*.whl")
    return wheel


def install_into_fresh_venv(wheel: Path, venv: Path) -> Path:
    """A venv without pip and without system site-packages; the wheel goes in with the pinned versions."""
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=venv.parent, timeout=120)
    python = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-compile",
          "-c", str(ROOT / "constraints.txt"), str(wheel)], cwd=venv.parent, timeout=600)
    return python


def test_the_wheel_flies_paper_yaml_outside_the_checkout(tmp_path):
    wheel = build_wheel(tmp_path)
    venv = tmp_path / "venv"
    python = install_into_fresh_venv(wheel, venv)
    away = tmp_path / "elsewhere"  # cwd: neither the checkout nor the venv
    away.mkdir()

    where = _run([str(python), "-c", f"""
import importlib, json
from importlib.resources import files
mods = {{name: importlib.import_module(name).__file__ for name in {PACKAGES!r}}}
data = [str(files("uav_sim.config") / "presets" / "drones2024.yaml"),
        str(files("uav_sim.ros.transport") / "data" / "fastdds_lossy_radio.xml")]
print(json.dumps({{"modules": mods, "data": data, "editable": any("__editable__" in m for m in mods.values())}}))
"""], cwd=away, timeout=120)
    found = json.loads(where.stdout)
    assert not found["editable"]
    for path in [*found["modules"].values(), *found["data"]]:
        assert Path(path).resolve().is_relative_to(venv.resolve()), path  # installed, not the checkout
        assert not Path(path).resolve().is_relative_to(ROOT), path
        assert Path(path).is_file(), path

    flown = _run([str(venv / "bin" / "uav-formation"), *FLIGHT], cwd=away, timeout=600, NUMBA_DISABLE_JIT="1")
    record = json.loads(flown.stdout)
    assert record["scenario"] == "paper-line6" and record["n_uavs"] == 6 and record["steps"] == 200
    assert set(METRIC_KEYS) <= set(record)

    checkout = _run([*CLI, *FLIGHT], cwd=away, timeout=600)
    expected = json.loads(checkout.stdout)
    for key in METRIC_KEYS:
        assert record[key] == pytest.approx(expected[key], rel=1e-9, abs=1e-12), key
