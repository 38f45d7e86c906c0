"""`uav-formation bag info`: a bag's metadata in the shape of `ros2 bag info`, without ROS.

The block is the one rosbag2 prints (rosbag2_py's format_bag_meta_data: labels padded to 19
columns, sizes in KiB/MiB, times in local time with seconds since the epoch in brackets, one
"Topic: ... | Type: ... | Count: ... | Serialization Format: ..." line per topic, then the
service lines, none here). Two differences, both deliberate: fractions of a second are
zero-padded (rosbag2 prints 12.5 s for 12.005 s), and a mission bag adds what it carries
besides: the scenario it flew and the steps a node did not publish (records.gaps).

Read from metadata.yaml with the configs' limited YAML loader: a hostile file is one line of
error (ValueError), never a hang.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

LABEL = 19  # rosbag2's indentation: the longest label ("Topic information: ") plus nothing
UNITS = ("B", "KiB", "MiB", "GiB", "TiB")


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type: str
    count: int
    serialization_format: str
    type_hash: str = ""


@dataclass(frozen=True)
class BagInfo:
    """What `bag info` shows of a bag directory."""

    files: list[str]
    size_bytes: int
    storage_id: str
    ros_distro: str
    start_ns: int
    duration_ns: int
    message_count: int
    topics: list[TopicInfo]
    scenario: str | None = None  # "paper: 6 UAVs, 1200 steps of 10 ms"
    gaps: dict[str, list[tuple[int, int]]] = field(default_factory=dict)


def _get(d: Any, *keys: str, default: Any = None) -> Any:
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def _int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"metadata.yaml: {what} is not an integer")
    return value


def read_info(bag: str | Path) -> BagInfo:
    """The metadata of a bag directory (ValueError, one line, when it is not a readable bag)."""
    from uav_sim.config.model import ConfigError
    from uav_sim.config.reader import load_yaml
    from uav_sim.records.gaps import read_gaps

    bag = Path(bag)
    meta_path = bag / "metadata.yaml"
    if not meta_path.is_file():
        raise ValueError(f"{bag}: not a bag directory (no metadata.yaml)")
    try:
        doc = load_yaml(meta_path)
    except ConfigError as exc:
        raise ValueError(f"metadata.yaml: {exc.problem}") from None
    meta = _get(doc, "rosbag2_bagfile_information")
    if not isinstance(meta, dict):
        raise ValueError("metadata.yaml: no rosbag2_bagfile_information mapping")
    files = [str(f) for f in (meta.get("relative_file_paths") or [])]
    topics = []
    for entry in meta.get("topics_with_message_count") or []:
        tm = _get(entry, "topic_metadata", default={})
        if not isinstance(tm, dict) or not isinstance(tm.get("name"), str):
            raise ValueError("metadata.yaml: a topic without a name")
        topics.append(TopicInfo(tm["name"], str(tm.get("type", "")), _int(_get(entry, "message_count", default=0),
                                f"the message count of {tm['name'][:60]}"),
                                str(tm.get("serialization_format", "")), str(tm.get("type_description_hash") or "")))
    size = sum((bag / f).stat().st_size for f in files if (bag / f).is_file())
    return BagInfo(files=files, size_bytes=size, storage_id=str(meta.get("storage_identifier", "")),
                   ros_distro=str(meta.get("ros_distro") or "unknown"),
                   start_ns=_int(_get(meta, "starting_time", "nanoseconds_since_epoch", default=0), "starting_time"),
                   duration_ns=_int(_get(meta, "duration", "nanoseconds", default=0), "duration"),
                   message_count=_int(meta.get("message_count", 0), "message_count"), topics=topics,
                   scenario=_scenario_line(bag), gaps=read_gaps(bag))


def _scenario_line(bag: Path) -> str | None:
    """The scenario the bag's mission flew, in a few words (None without scenario.yaml)."""
    from uav_sim.config.model import ConfigError
    from uav_sim.config.scenario import load_scenario

    if not (bag / "scenario.yaml").is_file():
        return None
    try:
        s = load_scenario(bag / "scenario.yaml")
    except ConfigError as exc:
        return f"unreadable ({exc.problem[:80]})"
    return f"{s.name}: {s.n} UAVs, {s.steps} steps of {s.dt * 1e3:g} ms"


def format_size(n_bytes: int) -> str:
    """rosbag2's bag size: bytes as an integer, larger units with one decimal."""
    size, unit = float(n_bytes), 0
    while size >= 1024 and unit < len(UNITS) - 1:
        size /= 1024
        unit += 1
    return f"{size:.0f} {UNITS[unit]}" if unit == 0 else f"{size:.1f} {UNITS[unit]}"


def _seconds(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns // 1_000_000 % 1000:03d}"


def format_time(ns: int) -> str:
    """rosbag2's time point: local date and time, then seconds since the epoch."""
    t = time.localtime(ns // 1_000_000_000)
    return f"{time.strftime('%b %e %Y %H:%M:%S', t)}.{ns // 1_000_000 % 1000:03d} ({_seconds(ns)})"


def _column(label: str, lines: list[str]) -> list[str]:
    """The label, then the first line beside it and the rest indented under it."""
    lines = lines or [""]
    return [f"{label:<{LABEL}}{lines[0]}", *(" " * LABEL + ln for ln in lines[1:])]


def format_info(info: BagInfo) -> str:
    """The `ros2 bag info` block of a bag, and the mission's lines after it."""
    topics = [f"Topic: {t.name} | Type: {t.type} | Count: {t.count} | Serialization Format: {t.serialization_format}"
              for t in info.topics]
    out = ["", *_column("Files:", info.files), *_column("Bag size:", [format_size(info.size_bytes)]),
           *_column("Storage id:", [info.storage_id]), *_column("ROS Distro:", [info.ros_distro]),
           *_column("Duration:", [_seconds(info.duration_ns) + "s"]),
           *_column("Start:", [format_time(info.start_ns)]),
           *_column("End:", [format_time(info.start_ns + info.duration_ns)]),
           *_column("Messages:", [str(info.message_count)]), *_column("Topic information:", topics),
           *_column("Service:", ["0"]), *_column("Service information:", [])]
    if info.scenario is not None:
        out += _column("Scenario:", [info.scenario])
    if info.gaps:
        out += _column("Gaps:", [f"{node}: steps " + ", ".join(f"{a}-{b}" for a, b in ranges)
                                 for node, ranges in sorted(info.gaps.items())])
    return "\n".join(out) + "\n"


def format_topic_names(info: BagInfo) -> str:
    """`ros2 bag info -t`: the topic names, one a line."""
    return "".join(f"{t.name}\n" for t in info.topics)
