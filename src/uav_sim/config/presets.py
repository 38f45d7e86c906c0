"""Vehicle presets: named vehicle files, shipped as package data and read through importlib.resources.

A scenario's `vehicle:` is a preset name, a mapping, or a mapping with `preset:` whose fields
override the preset's. A `vehicles/<name>.yaml` next to the scenario wins over a shipped preset.
"""

from __future__ import annotations

import math
from importlib.resources import files
from pathlib import Path
from typing import Any

from uav_sim.config.model import ConfigError
from uav_sim.config.reader import Reader, load_yaml, short
from uav_sim.config.vehicle_params import VehicleParams

PRESETS = files("uav_sim.config") / "presets"  # vehicle presets shipped as package data


def _preset_path(name: str, scenario_dir: Path) -> Path | None:
    for base in (scenario_dir / "vehicles", PRESETS):
        candidate = base / f"{name}.yaml"
        if candidate.is_file():
            return candidate
    return None


def available_presets(scenario_dir: Path) -> list[str]:
    """Names of the presets a scenario in scenario_dir can use (its vehicles/ folder and the shipped ones)."""
    names = set()
    for base in (scenario_dir / "vehicles", PRESETS):
        if base.is_dir():
            names.update(p.stem for p in base.glob("*.yaml"))
    return sorted(names)


def _read_preset(r: Reader, name: Any, scenario_dir: Path, key: str) -> dict[str, Any]:
    if not isinstance(name, str):
        r.fail(f"expected a preset name, got {short(name)}", key)
    path = _preset_path(name, scenario_dir)
    if path is None:
        known = ", ".join(available_presets(scenario_dir)) or "none"
        raise ConfigError(r.source, key, f"unknown vehicle preset {short(name)} (known: {known})")
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "", "expected a mapping")
    return data


def read_vehicle(r: Reader, scenario_dir: Path) -> VehicleParams:
    """The scenario's `vehicle:` (preset, mapping, or preset with overrides) as checked VehicleParams."""
    spec = r.raw("vehicle", required=True)
    base: dict[str, Any] = {}
    name = "custom"
    if isinstance(spec, dict) and "preset" in spec:
        spec = dict(spec)
        preset = spec.pop("preset")
        base, name = _read_preset(r, preset, scenario_dir, "vehicle.preset"), str(preset)
    elif isinstance(spec, str):
        base, name, spec = _read_preset(r, spec, scenario_dir, "vehicle"), spec, {}
    elif not isinstance(spec, dict):
        r.fail("expected a preset name or a mapping", "vehicle")
    merged = {**base, **spec}
    if isinstance(base.get("gains"), dict) and isinstance(spec.get("gains"), dict):
        merged["gains"] = {**base["gains"], **spec["gains"]}
    v = Reader(r.source, merged, "vehicle")
    gains = v.sub("gains")
    params = VehicleParams(
        mass=v.number("mass", positive=True),
        gravity=v.number("gravity", positive=True),
        drag_model=v.string("drag_model", choices=("linear", "quadratic")),
        drag=tuple(v.vector("drag", 3, nonneg=True)),
        tilt_max=tuple(v.vector("tilt_max", 2, positive=True)),
        f_max=v.number("f_max", positive=True),
        k1z=gains.number("k1z", 100.0, positive=True),
        k2z=gains.number("k2z", 20.0, nonneg=True),
        k1_angle=gains.number("k1_angle", 100.0, positive=True),
        k2_angle=gains.number("k2_angle", 15.0, nonneg=True),
        k1_pos=tuple(gains.vector("k1_pos", 2, [1.2, 1.2], positive=True, broadcast=True)),
        k2_pos=tuple(gains.vector("k2_pos", 2, [1.0, 1.0], nonneg=True, broadcast=True)),
        velocity_feedforward=gains.boolean("velocity_feedforward", True),
        accel_feedforward=gains.boolean("accel_feedforward", True),
        name=name,
    )
    gains.finish()
    v.finish()
    if max(params.tilt_max) >= math.pi / 2:
        v.fail("tilt limits must be below pi/2 rad", "tilt_max")
    if params.f_max <= params.mass * params.gravity:
        v.fail(f"f_max {params.f_max} N cannot lift m g = {params.mass * params.gravity:.3g} N", "f_max")
    return params
