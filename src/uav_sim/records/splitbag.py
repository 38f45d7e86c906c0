"""Crash-safe rosbag2 MCAP bags: split files, chunks on disk as they fill, and recovery.

rosbags' writer keeps a file's chunks in memory until it closes, so a SIGKILL loses the
whole bag. This writer (on the `mcap` library) writes each zstd chunk as soon as it is
full, starts a new file every `split_s` seconds of message time (rosbag2's
`<bag>_<i>.mcap` naming) and writes metadata.yaml at close. A recorder killed with
SIGKILL therefore leaves every finished split intact and the open split cut after its
last complete chunk; `recover` rewrites that last file from its complete chunks and
writes the metadata, after which rosbags, mcap-ros2-support and `ros2 bag` read it.
Pure Python (mcap, yaml): no ROS needed, so bags can be repaired anywhere.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import yaml

METADATA = "metadata.yaml"
SPLIT_S = 2.0
CHUNK_BYTES = 128 * 1024  # smaller chunks: less is lost with the open split
MAX_LOG_NS = 2**64 - 1  # MCAP log and publish times are uint64 nanoseconds
ROS_DISTRO = "jazzy"


def qos_yaml(profiles: list[dict[str, Any]]) -> str:
    """rosbag2's serialized offered_qos_profiles (a YAML list)."""
    return yaml.safe_dump(profiles, sort_keys=False)


@dataclass
class Topic:
    name: str
    type_name: str
    msgdef: str  # ros2msg definition text (with its dependencies)
    rihs01: str  # type description hash
    qos: list[dict[str, Any]]

    @cached_property
    def qos_text(self) -> str:
        """qos as rosbag2 writes it (made once: every split file repeats it)."""
        return qos_yaml(self.qos)


@dataclass
class FileSummary:
    path: str
    count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    per_topic: dict[str, int] = field(default_factory=dict)

    def add(self, topic: str, t_ns: int) -> None:
        self.count += 1
        self.per_topic[topic] = self.per_topic.get(topic, 0) + 1
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = t_ns if self.end_ns is None else max(self.end_ns, t_ns)


class SplitBagWriter:
    """Write a rosbag2 (version 9) MCAP bag in files of `split_s` seconds of message time."""

    def __init__(self, bag: Path, split_s: float = SPLIT_S, chunk_bytes: int = CHUNK_BYTES):
        if split_s <= 0:
            raise ValueError(f"split duration must be > 0 s, got {split_s}")
        self.bag = Path(bag)
        self.bag.mkdir(parents=True, exist_ok=False)
        self.split_ns = int(round(split_s * 1e9))
        self.chunk_bytes = chunk_bytes
        self.topics: dict[str, Topic] = {}
        self.files: list[FileSummary] = []
        self._writer = None
        self._stream = None
        self._channels: dict[str, int] = {}
        self._window_end = None
        self._newest_ns = 0  # the newest log time written: a late message is logged at it
        self.closed = False

    def add_topic(self, topic: Topic) -> None:
        if self._writer is not None:
            raise RuntimeError("add every topic before the first message")
        self.topics[topic.name] = topic

    def _open(self, t_ns: int) -> None:
        from mcap.writer import CompressionType, Writer

        self._finish_file()
        index = len(self.files)
        path = f"{self.bag.name}_{index}.mcap"
        # closed in _finish_file; flushed after every message, so a finished chunk is on disk
        self._stream = open(self.bag / path, "wb")  # noqa: SIM115
        w = Writer(self._stream, chunk_size=self.chunk_bytes, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="uav-formation splitbag")
        self._channels = {}
        schemas: dict[str, int] = {}  # one schema a type, shared by its topics (as rosbag2 writes them)
        for t in self.topics.values():
            if t.type_name not in schemas:
                schemas[t.type_name] = w.register_schema(name=t.type_name, encoding="ros2msg", data=t.msgdef.encode())
            # the channel metadata rosbag2's MCAP plugin writes (mcap_storage.cpp, create_topic)
            self._channels[t.name] = w.register_channel(topic=t.name, message_encoding="cdr",
                                                        schema_id=schemas[t.type_name],
                                                        metadata={"offered_qos_profiles": t.qos_text,
                                                                  "topic_type_hash": t.rihs01})
        # the plugin's metadata record (update_metadata), from which a lone file gives its ROS distro
        w.add_metadata(name="rosbag2", data={"ROS_DISTRO": ROS_DISTRO})
        self._writer = w
        self.files.append(FileSummary(path))
        self._window_end = (t_ns // self.split_ns + 1) * self.split_ns

    def open_first(self, t_ns: int = 0) -> None:
        """Open the file of time t_ns now (imports, schemas, channels: 37 ms measured at N = 24),
        so that the mission's first messages do not wait for it."""
        if self._writer is None and not self.closed:
            self._open(t_ns)

    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Add one message stamped t_ns; ValueError, before anything is written, for a time that
        is no uint64 (an MCAP log time), so the file stays whole.

        The log time is t_ns, or the newest log time written if t_ns is older (a message that
        arrived late): log times then never go back, within a file or across the split files,
        and each file holds one contiguous range of them, as a recorder logging at receive
        time writes. The stamp itself stays in the message's publish time (and its header)."""
        if self.closed:
            return
        if not 0 <= t_ns <= MAX_LOG_NS:
            raise ValueError(f"log time {t_ns} ns is outside 0..2^64-1")
        log_ns = t_ns if t_ns > self._newest_ns else self._newest_ns
        self._newest_ns = log_ns
        if self._writer is None or log_ns >= self._window_end:
            self._open(log_ns)
        self._writer.add_message(channel_id=self._channels[topic], log_time=log_ns, publish_time=t_ns,
                                 data=bytes(data))
        self._stream.flush()  # cheap unless the writer just emitted a chunk
        self.files[-1].add(topic, log_ns)

    def _finish_file(self) -> None:
        if self._writer is not None:
            self._writer.finish()
            self._stream.close()
            self._writer = self._stream = None

    def close(self) -> None:
        """Finish the open file and write metadata.yaml (idempotent)."""
        if self.closed:
            return
        self.closed = True
        self._finish_file()
        write_metadata(self.bag, self.files, self.topics)


# what a reader must know of this stack's bags (read_bag): the Odometry twist is in the body
# frame (uav_msgs_py.odometry_frames); bags without the key have the world twist of before
ODOMETRY_TWIST_KEY = "uav_formation.odometry_twist"
CUSTOM_DATA = {ODOMETRY_TWIST_KEY: "body"}


def write_metadata(bag: Path, files: list[FileSummary], topics: dict[str, Topic]) -> Path:
    """rosbag2 metadata.yaml (version 9, storage mcap) for these files."""
    counts: dict[str, int] = {}
    for f in files:
        for t, n in f.per_topic.items():
            counts[t] = counts.get(t, 0) + n
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start, end = (min(starts), max(ends)) if starts else (0, 0)
    info = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.count for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": t.qos, "type_description_hash": t.rihs01},
             "message_count": counts.get(t.name, 0)} for t in topics.values()],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                   "duration": {"nanoseconds": (f.end_ns or 0) - (f.start_ns or 0)}, "message_count": f.count}
                  for f in files],
        "custom_data": dict(CUSTOM_DATA),
        "ros_distro": ROS_DISTRO,
    }
    path = bag / METADATA
    tmp = bag / (METADATA + ".tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    tmp.replace(path)
    return path


# --- recovery -------------------------------------------------------------------------------------

@dataclass
class RecoverReport:
    files: int
    messages: int
    cut_files: list[str]  # files that were cut short and rewritten from their complete chunks
    kept_from_cut: int  # messages kept from those


def _read_records(path: Path) -> tuple[dict, dict, list, bool]:
    """Schemas, channels and messages of every complete chunk; whether the file ended cleanly."""
    from mcap.records import Channel, DataEnd, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    messages: list = []
    clean = False
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, (DataEnd, Footer)):
                    clean = True
        except Exception:  # the cut: a chunk or record that ends early
            clean = False
    return schemas, channels, messages, clean


def recover(bag: Path) -> RecoverReport:
    """Make a bag whose last file was cut short readable again (metadata rebuilt).

    Raises ValueError with a one-line reason when `bag` is not a bag directory.
    """
    bag = Path(bag)
    if not bag.is_dir():
        raise ValueError(f"{bag}: not a directory")
    paths = sorted(bag.glob("*.mcap"), key=_split_index)
    if not paths:
        raise ValueError(f"{bag}: no .mcap files here")
    files: list[FileSummary] = []
    topics: dict[str, Topic] = {}
    to_rewrite = []
    for path in paths:  # read everything first: a directory with nothing readable is left as it is
        schemas, channels, messages, clean = _read_records(path)
        for ch in channels.values():
            sch = schemas.get(ch.schema_id)
            if sch is None or ch.topic in topics:
                continue
            qos = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "[]")) or []
            topics[ch.topic] = Topic(ch.topic, sch.name, sch.data.decode(), _rihs01(sch.name), qos)
        summary = FileSummary(path.name)
        for m in messages:
            if m.channel_id in channels:
                summary.add(channels[m.channel_id].topic, m.log_time)
        if not clean:
            to_rewrite.append((path, schemas, channels, messages, summary.count))
        files.append(summary)
    if not any(f.count for f in files):
        raise ValueError(f"{bag}: no readable message in its {len(paths)} .mcap file(s); not a bag, nothing changed")
    cut = [path.name for path, *_ in to_rewrite]
    kept = sum(count for *_, count in to_rewrite)
    for path, schemas, channels, messages, _ in to_rewrite:
        _rewrite(path, schemas, channels, messages)
    write_metadata(bag, files, topics)
    return RecoverReport(len(files), sum(f.count for f in files), cut, kept)


def _split_index(path: Path) -> tuple[int, str]:
    tail = path.stem.rsplit("_", 1)[-1]
    return (int(tail), path.name) if tail.isdigit() else (-1, path.name)


def _rihs01(type_name: str) -> str:
    try:
        from rosbags.typesys import Stores, get_typestore

        return get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name)
    except Exception:  # a type rosbags does not know: the hash is optional for readers
        return ""


def _rewrite(path: Path, schemas: dict, channels: dict, messages: list) -> None:
    """Replace a cut file by a complete one with the same records; the original is kept as .cut."""
    from mcap.writer import CompressionType, Writer

    tmp = path.with_suffix(".mcap.tmp")
    with open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="uav-formation bag recover")
        sid = {old: w.register_schema(name=s.name, encoding=s.encoding, data=s.data) for old, s in schemas.items()}
        cid = {old: w.register_channel(topic=c.topic, message_encoding=c.message_encoding,
                                       schema_id=sid.get(c.schema_id, 0), metadata=dict(c.metadata))
               for old, c in channels.items()}
        w.add_metadata(name="rosbag2", data={"ROS_DISTRO": ROS_DISTRO})
        for m in messages:
            if m.channel_id in cid:
                w.add_message(channel_id=cid[m.channel_id], log_time=m.log_time, publish_time=m.publish_time,
                              data=m.data, sequence=m.sequence)
        w.finish()
    shutil.move(path, path.with_suffix(".mcap.cut"))
    tmp.replace(path)
