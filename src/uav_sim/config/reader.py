"""Reading scenario YAML: a loader with limits, and typed access with one-line errors.

The loader (LimitedLoader) refuses duplicate keys, files over MAX_FILE_BYTES, nesting deeper
than MAX_DEPTH and documents over MAX_NODES values once aliases are expanded. Every check of a
value's type and range (number, positive, non-negative, vector length, choice) lives here, so a
bad value anywhere reports as 'file: key.path: problem', the value cut to MAX_QUOTED characters.
"""

from __future__ import annotations

import math
import reprlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_sim.config.model import ConfigError

MAX_FILE_BYTES = 1_000_000  # a 1,000-UAV scenario is about 60 kB
MAX_DEPTH = 64  # nesting of mappings and lists (a scenario needs 5)
MAX_NODES = 50_000  # scalars, lists and mappings after alias expansion (a 200-UAV scenario: about 2,500)
MAX_QUOTED = 80  # characters of a value quoted in an error message

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 6
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = MAX_QUOTED


def short(value: Any) -> str:
    """repr(value) cut to about MAX_QUOTED characters + "...", without building the full repr
    (a value expanded from YAML aliases can be gigabytes long)."""
    text = _REPR.repr(value)
    return text if len(text) <= MAX_QUOTED else text[:MAX_QUOTED] + "..."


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
            self.fail(f"expected an integer, got {short(value)}", name)
        if value < minimum:
            self.fail(f"must be >= {minimum}, got {value}", name)
        return value

    def boolean(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            self.fail(f"expected true or false, got {short(value)}", name)
        return value

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            self.fail(f"expected a string, got {short(value)}", name)
        if choices and value not in choices:
            self.fail(f"unknown value {short(value)} (expected one of: {', '.join(choices)})", name)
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
        r.fail(f"expected a number, got {short(value)}", name)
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
        r.fail(f"expected a list of {length} numbers, got {short(value)}", name)
    return np.array([check_number(r, f"{name}[{i}]", v, positive, nonneg) for i, v in enumerate(value)])


class _Refused(ValueError):
    """A YAML document the loader will not read (duplicate key, too deep, too many nodes)."""


# libyaml's parser when PyYAML has it (the pure-Python one reads about 20 kB/s on a busy
# machine: a 1 MB file would take a minute); PyYAML's Python composer either way, for the limits
try:
    from yaml.cyaml import CParser

    _PARSING: tuple[type, ...] = (CParser,)
except ImportError:  # PyYAML built without libyaml
    _PARSING = (yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser)


class LimitedLoader(yaml.composer.Composer, *_PARSING, yaml.constructor.SafeConstructor, yaml.resolver.Resolver):
    """PyYAML's safe loader with limits, for files nobody has checked.

    A key given twice in one mapping is an error (PyYAML keeps the last one silently, so a
    second `dt:` would override the first without a word). Nesting deeper than MAX_DEPTH is
    refused as it is composed (PyYAML's composer recurses: 5,000 levels end in a
    RecursionError). Every node is counted as it would be expanded, an alias counting all the
    nodes of its anchor, and a document beyond MAX_NODES is refused there: nested anchors
    (an "alias bomb") cost the loader little, since aliases share one node, but whatever walks
    or prints the data afterwards expands them.
    """

    def __init__(self, stream: str):
        if len(_PARSING) == 1:
            _PARSING[0].__init__(self, stream)
        else:
            for base in _PARSING:
                base.__init__(self, *([stream] if base is yaml.reader.Reader else []))
        yaml.composer.Composer.__init__(self)
        yaml.constructor.SafeConstructor.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        self._depth = 0
        self._expanded = 0
        self._sizes: dict[int, int] = {}  # id(node) -> its expanded node count

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(f"nested deeper than {MAX_DEPTH} levels (line {self.peek_event().start_mark.line + 1})")
        node = super().compose_node(parent, index)
        self._depth -= 1
        size = self._sizes.get(id(node))
        if size is None:  # a new node: its children are counted already
            children = node.value if isinstance(node, yaml.CollectionNode) else ()
            flat = [c for pair in children for c in pair] if isinstance(node, yaml.MappingNode) else children
            size = 1 + sum(self._sizes.get(id(c), 1) for c in flat)
            self._sizes[id(node)] = size
            self._expanded += 1
        else:  # an alias: it repeats its anchor's nodes
            self._expanded += size
        if size > MAX_NODES or self._expanded > MAX_NODES:
            raise _Refused(f"more than {MAX_NODES:,} values once its aliases are expanded "
                           f"(line {node.start_mark.line + 1})")
        return node

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, str | int | float | bool) and key in seen:
                raise _Refused(f"key {short(key)} given twice (line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def load_text(text: str, source: str) -> Any:
    """Parse YAML text with LimitedLoader; anything it refuses or cannot parse is a ConfigError."""
    if len(text) > MAX_FILE_BYTES:
        raise ConfigError(source, "", f"larger than {MAX_FILE_BYTES:,} bytes: not a scenario file")
    loader = LimitedLoader(text)
    try:
        return loader.get_single_data()  # a SafeLoader: plain data only
    except _Refused as exc:
        raise ConfigError(source, "", str(exc)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "syntax error"
        if "nesting depth" in problem:  # libyaml's own bound, met first in flow style
            problem = f"nested deeper than {MAX_DEPTH} levels"
        raise ConfigError(source, "", f"invalid YAML{where}: {str(problem)[:MAX_QUOTED]}") from None
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file within the limits above; unreadable, oversized or malformed files raise ConfigError."""
    path = Path(path)
    try:
        if path.is_file() and path.stat().st_size > MAX_FILE_BYTES:
            raise ConfigError(str(path), "", f"larger than {MAX_FILE_BYTES:,} bytes: not a scenario file")
        with path.open(encoding="utf-8") as f:
            text = f.read(MAX_FILE_BYTES + 1)  # a pipe or /dev/zero is not read to its end
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), "", f"not UTF-8 text (byte {exc.start})") from None
    return load_text(text, str(path))


def load_raw(path: str | Path) -> dict:
    """A scenario file as its raw mapping (before overrides and validation)."""
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "", "expected a mapping at the top level")
    return data
