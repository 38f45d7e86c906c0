"""Steps a UAV did not publish in a recorded mission, and the file in the bag that marks them.

A fault leaves a UAV's topics short: a killed UAV stops; a respawned one is absent from its kill
to its rejoin; a realtime node resumed far behind after a pause rejoins at the due step and never
publishes the steps in between (core.step_rules). The recorder writes the gaps it accepted into
gaps.yaml beside the chunks, so that `score`, `report` and `load_bag` read such a bag offline
with the run's own metrics. A topic short for any other reason (a recorder that lost messages)
is not marked, and the bag stays incomplete.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from uav_sim.core.inbox import STALE_STEPS

__all__ = ["GAPS_FILE", "MIN_SKIP_STEPS", "accepted_gaps", "dropped_topic_done", "held_or_bad", "is_skip",
           "missing_ranges", "read_gaps", "union_missing", "write_gaps"]

GAPS_FILE = "gaps.yaml"
# a run of missing steps at least this long, with the owner's last step held, is a rejoin's skip
# (a node rejoins only when it is this far behind: step_rules.PAUSE_REJOIN_STEPS), not lost messages
MIN_SKIP_STEPS = STALE_STEPS


def _as_bool(held: Sequence[bool] | bytes | bytearray | np.ndarray) -> np.ndarray:
    """Steps held as a bool array (a recorder's bytearray of 0/1 too)."""
    return np.asarray(np.frombuffer(held, np.uint8) if isinstance(held, (bytes, bytearray)) else held, bool)


def missing_ranges(held: Sequence[bool] | bytes | bytearray | np.ndarray) -> list[tuple[int, int]]:
    """(first, last) of every run of steps not held, inclusive, in step order."""
    missing = ~_as_bool(held)
    if not missing.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], missing.view(np.int8), [0]))))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def is_skip(held: Sequence[bool] | bytes | bytearray | np.ndarray) -> bool:
    """A topic whose owner published its last step and skipped only runs of MIN_SKIP_STEPS or more:
    what a node that rejoined after a pause leaves, and lost messages do not."""
    ranges = missing_ranges(held)
    return bool(ranges) and ranges[-1][1] < len(held) - 1 and all(b - a + 1 >= MIN_SKIP_STEPS for a, b in ranges)


def dropped_topic_done(held: bytes | bytearray) -> bool:
    """A dropped node's topic holds all it will: the node died and did not come back (no step held
    after a missing one), or it came back (respawned) and its last step is in."""
    return held[-1] == 1 or held.rfind(1) < held.find(0)


def held_or_bad(held: bytes | bytearray, bad: Collection[int]) -> bool:
    """Every step of a topic came from its owner: held, or sent with bad values only (a run that blew
    up; read_bag keeps such a step as NaN), so the topic is complete for a recorder."""
    return all(h or k in bad for k, h in enumerate(held))


def union_missing(helds: Iterable[Sequence[bool] | bytes | bytearray | np.ndarray]) -> list[tuple[int, int]]:
    """The steps missing on any of a node's topics, as missing_ranges."""
    held = None
    for h in map(_as_bool, helds):
        held = h if held is None else held & h
    return [] if held is None else missing_ranges(held)


def accepted_gaps(held: Mapping[str, bytes | bytearray | np.ndarray], owner: Mapping[str, str],
                  dropped: Collection[str], realtime: bool) -> dict[str, list[tuple[int, int]]]:
    """node -> the steps it did not publish, for every UAV node whose short topics a recorder accepts:
    it dropped out (killed, or given up on by the lockstep clock; a respawned one came back), or,
    in realtime, each of its short topics is a skip (is_skip). held: topic -> steps held, owner:
    topic -> node. Anything else short is not a gap: the bag stays incomplete."""
    by_node: dict[str, list[str]] = {}
    for t, node in owner.items():
        if node.startswith("uav_") and t in held:
            by_node.setdefault(node, []).append(t)
    out = {}
    for node, topics in by_node.items():
        short = [t for t in topics if not all(held[t])]
        if short and (node in dropped or (realtime and all(is_skip(held[t]) for t in short))):
            out[node] = union_missing(held[t] for t in topics)
    return out


def write_gaps(bag: Path, gaps: Mapping[str, Sequence[tuple[int, int]]]) -> None:
    """gaps.yaml in the bag directory: node -> [[first, last], ...] (nothing when there are none)."""
    import yaml

    if gaps:
        text = yaml.safe_dump({n: [[int(a), int(b)] for a, b in r] for n, r in sorted(gaps.items())},
                              default_flow_style=None, sort_keys=True)
        (Path(bag) / GAPS_FILE).write_text(
            "# steps each node did not publish (first, last; inclusive): a kill, a respawn's absence,\n"
            "# a realtime rejoin after a pause. Written by the recorder; read by uav_sim.records.bagio.\n" + text)


def read_gaps(bag: Path) -> dict[str, list[tuple[int, int]]]:
    """The gaps a bag's recorder marked (none for a bag without gaps.yaml); ValueError when unusable.
    Read with the configs' limited YAML loader (size, aliases, depth)."""
    from uav_sim.config.model import ConfigError
    from uav_sim.config.reader import load_yaml

    path = Path(bag) / GAPS_FILE
    if not path.is_file():
        return {}
    try:
        data = load_yaml(path)
    except ConfigError as exc:
        raise ValueError(f"{GAPS_FILE}: {exc.problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{GAPS_FILE} is not a mapping of node to step ranges")
    out: dict[str, list[tuple[int, int]]] = {}
    for node, ranges in data.items():
        try:
            pairs = [(int(a), int(b)) for a, b in ranges]
        except (TypeError, ValueError):
            raise ValueError(f"{GAPS_FILE}: {str(node)[:40]!r} is not a list of [first, last] steps") from None
        if not isinstance(node, str) or any(a > b or a < 0 for a, b in pairs):
            raise ValueError(f"{GAPS_FILE}: {str(node)[:40]!r} has a range that is not [first <= last]")
        out[node] = pairs
    return out
