"""The Table-2 ablation ladder (DESIGN.md section 6) as overrides of a scenario.

traditional     first-order pinned consensus, no rate feed-forward, no correction
no_ref          Ren consensus, xi_c = xi_r (no reference controller)
ref_pd          Ren consensus + max-distance feedback + reference PD + QP, hand gains
proposed        ref_pd with tuned parameters (a tuned file); equals ref_pd without one
leader_follower followers track UAV 1's position plus offset, no consensus
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from uav_sim.config.reader import short
from uav_sim.config.scenario import ConfigError, Scenario, load_raw, load_scenario

VARIANTS = ("traditional", "no_ref", "ref_pd", "proposed", "leader_follower")

_OVERRIDES: dict[str, dict[str, Any]] = {
    "traditional": {"consensus.law": "first_order", "reference_ctrl.enabled": False},
    "no_ref": {"consensus.law": "ren", "reference_ctrl.enabled": False},
    "ref_pd": {"consensus.law": "ren", "reference_ctrl.enabled": True},
    "proposed": {"consensus.law": "ren", "reference_ctrl.enabled": True},
    "leader_follower": {"consensus.law": "leader_follower", "reference_ctrl.enabled": False},
}


def tuned_path(config: Path, raw: dict, explicit: str | None) -> Path | None:
    """The tuned-parameter file of `proposed`: --tuned, else the scenario's `tuned:` key."""
    if explicit:
        return Path(explicit)
    value = raw.get("tuned")
    if value is None:
        return None
    if not isinstance(value, str):
        raise ConfigError(str(config), "tuned", f"expected a file path, got {short(value)}")
    return config.parent / value


def read_tuned(path: Path) -> dict[str, Any]:
    """A tuned file holds `params: {dotted.key: value}` (plus free-form metadata)."""
    data = load_raw(path)
    params = data.get("params")
    if not isinstance(params, dict) or not params:
        raise ConfigError(str(path), "params", "expected a non-empty mapping of key.path: value")
    return params


def load_variant(config: str | Path, variant: str, overrides: list[str] | None = None,
                 tuned: str | None = None, *, allow_unstable: bool = False) -> tuple[Scenario, Path | None]:
    """Scenario for one variant; returns it and the tuned file used (proposed only)."""
    if variant not in VARIANTS:
        raise ConfigError("--variant", "", f"unknown variant {variant!r} (expected one of: {', '.join(VARIANTS)})")
    config = Path(config)
    extra = dict(_OVERRIDES[variant])
    used = None
    if variant == "proposed":
        used = tuned_path(config, load_raw(config), tuned)
        if used is not None:
            extra.update(read_tuned(used))
            extra.update(_OVERRIDES[variant])
    return load_scenario(config, overrides, extra, allow_unstable=allow_unstable), used
