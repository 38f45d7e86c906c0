"""Reading scenario YAML: a loader that refuses duplicate keys, and typed access with one-line errors.

Every check of a value's type and range (number, positive, non-negative, vector length, choice)
lives here, so a bad value anywhere reports as 'file: key.path: problem'.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_sim.config.model import ConfigError


class Reader:
    """Typed access to a YAML mapping that reports errors as 'file: key.path: problem'."""

    def __init__(self, source: str, data: Any, path: str = ""):
        self.source, self.data, self.path = source, data, path
        if not isinstance(data, dict):
            self.fail("expected a mapping, got " + type(data).__name__)
        self.used: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def fail(self, problem: str, name: str | None = None) -> None:
        raise ConfigError(self.source, self.key(name) if name else self.path, problem)

    def has(self, name: str) -> bool:
        return name in self.data and self.data[name] is not None

    def raw(self, name: str, default: Any = ..., required: bool = False) -> Any:
        self.used.add(name)
        if name not in self.data or self.data[name] is None:
            if required or default is ...:
                self.fail("missing required key", name)
            return default
        return self.data[name]

    def sub(self, name: str, required: bool = False) -> Reader:
        value = self.raw(name, None if not required else ..., required)
        return Reader(self.source, {} if value is None else value, self.key(name))

    def number(self, name: str, default: Any = ..., *, positive: bool = False,
               nonneg: bool = False, required: bool = False) -> float:
        value = self.raw(name, default, required)
        if value is None:
            return value
        return check_number(self, name, value, positive, nonneg)

    def integer(self, name: str, default: Any = ..., *, minimum: int = 1) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(f"expected an integer, got {value!r}", name)
        if value < minimum:
            self.fail(f"must be >= {minimum}, got {value}", name)
        return value

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            self.fail(f"expected true or false, got {value!r}", name)
        return value

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            self.fail(f"expected a string, got {value!r}", name)
        if choices and value not in choices:
            self.fail(f"unknown value {value!r} (expected one of: {', '.join(choices)})", name)
        return value

    def vector(self, name: str, length: int, default: Any = ..., *, nonneg: bool = False,
               positive: bool = False, broadcast: bool = False) -> np.ndarray:
        value = self.raw(name, default)
        if broadcast and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value] * length
        return check_vector(self, name, value, length, nonneg=nonneg, positive=positive)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            self.fail("unknown key", unknown[0])


def check_number(r: Reader, name: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
    """A finite number (not a bool), optionally > 0 or >= 0; else r.fail names the key."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        r.fail(f"expected a number, got {value!r}", name)
    value = float(value)
    if not math.isfinite(value):
        r.fail(f"must be finite, got {value}", name)
    if positive and value <= 0:
        r.fail(f"must be > 0, got {value}", name)
    if nonneg and value < 0:
        r.fail(f"must be >= 0, got {value}", name)
    return value


def check_vector(r: Reader, name: str, value: Any, length: int, *, nonneg: bool = False,
                 positive: bool = False) -> np.ndarray:
    """A list of exactly `length` numbers, each checked as check_number does."""
    if not isinstance(value, (list, tuple)) or len(value) != length:
        r.fail(f"expected a list of {length} numbers, got {value!r}", name)
    return np.array([check_number(r, f"{name}[{i}]", v, positive, nonneg) for i, v in enumerate(value)])


class _DuplicateKey(ValueError):
    pass


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, but a key given twice in one mapping is an error (PyYAML keeps
    the last one silently, so a second `dt:` would override the first without a word)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise _DuplicateKey(f"key {key!r} given twice (line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file; unreadable or malformed files raise ConfigError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), "", f"not UTF-8 text (byte {exc.start})") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader: plain data only
    except _DuplicateKey as exc:
        raise ConfigError(str(path), "", str(exc)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        raise ConfigError(str(path), "", f"invalid YAML{where}: {problem}") from None


def load_raw(path: str | Path) -> dict:
    """A scenario file as its raw mapping (before overrides and validation)."""
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "", "expected a mapping at the top level")
    return data
