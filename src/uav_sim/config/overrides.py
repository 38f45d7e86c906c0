"""Overrides of a raw scenario mapping: `--set key.path=value`, tuned files and variants."""

from __future__ import annotations

from typing import Any

from uav_sim.config.model import ConfigError
from uav_sim.config.reader import load_text, short


def set_path(data: dict, dotted: str, value: Any, source: str = "--set") -> None:
    """Apply one `key.path=value` override to a raw scenario mapping."""
    keys = dotted.split(".")
    if not all(keys):
        raise ConfigError(source, dotted, "empty key in path")
    node = data
    for k in keys[:-1]:
        if node.get(k) is None:
            node[k] = {}
        if node is data and k == "vehicle" and isinstance(node[k], str):
            node[k] = {"preset": node[k]}  # override fields of a named preset
        if not isinstance(node[k], dict):
            raise ConfigError(source, dotted, f"{short(k)} is not a mapping")
        node = node[k]
    node[keys[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """'a.b=value' -> ('a.b', yaml-parsed value)."""
    if "=" not in text:
        raise ConfigError("--set", text, "expected key.path=value")
    key, _, raw = text.partition("=")
    try:
        value = load_text(raw, "--set")  # the limits of a scenario file (aliases, depth, size)
    except ConfigError as exc:
        raise ConfigError("--set", key, f"cannot parse value {short(raw)}: {exc.problem}") from None
    return key.strip(), value


def merge_overrides(data: dict, overrides: dict[str, Any], source: str) -> None:
    """Apply a flat {dotted.key: value} mapping (tuned files, variants) onto raw data."""
    for key, value in overrides.items():
        set_path(data, key, value, source)
