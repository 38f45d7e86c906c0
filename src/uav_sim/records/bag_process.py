"""A SplitBagWriter in a child process: the recorder's file work off its process's core.

rosbag2's recorder hands messages from its subscription callbacks to a writer thread
through a cache. In Python a thread shares the recording process's interpreter lock, so
the writing (mcap records, chunk indexes, zstd) would still take turns with the nodes of
that process; here it runs in a child process instead, on another core. The recorder
node appends each message to a buffer (a 14-byte header and the serialized bytes, no
copy of the values) and sends the buffer down a pipe every FLUSH_BYTES; the child
writes the bag exactly as SplitBagWriter does in-process.

The child ends in one of two ways:
- a close frame (the recorder's close()): it finishes the bag (indexes, summary,
  metadata.yaml), says "closed" with the CPU seconds it used after opening the bag, and
  exits 0;
- the end of the pipe without a close frame (the recorder's process was killed): it
  exits without finishing, so the bag is what a crash of the recorder leaves (every
  complete chunk on disk, no metadata) and `uav-formation bag recover` repairs it.
It ignores SIGINT and SIGTERM (a Ctrl-C reaches the whole process group): the recorder
closes it. Pure Python (mcap, yaml): no ROS.

Nothing a message holds stops the writer. A log time must be a uint64 in ns within the
mission (`max_log_ns`): a negative or later stamp, or a nanosec of 1e9 or more, is written
at the receive time instead (the newest log time written so far: the mission's time as
the bag knows it) and counted in `retimed`; a message over `max_bytes`, or too short to
hold a stamp, is counted in `skipped` and not written. Both count per topic
and reason. A message the child's writer still refuses is skipped and counted there. If
the child dies, the sender stops, counts what it could not hand over as `writer_failed`,
and close() repairs the bag from its complete chunks (splitbag.recover) and sets `error`:
it never raises, so the mission ends and scores what the bag holds.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import BinaryIO

from uav_sim.records.splitbag import SPLIT_S, SplitBagWriter, Topic, recover, write_metadata

FLUSH_BYTES = 32 * 1024  # what the recorder buffers before a write to the pipe
PIPE_BYTES = 1 << 20  # the pipe's capacity (Linux F_SETPIPE_SZ): a slow disk blocks the sender later
_HEAD = struct.Struct("<HqI")  # topic index, log time (ns), length of the serialized message
_CLOSE = 0xFFFF
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec (little-endian CDR)
_F_SETPIPE_SZ = 1031
START_TIMEOUT_S = 30.0
MAX_MESSAGE_BYTES = 4 << 20  # above it a message is skipped; the largest the project sends, the formation
# markers, is about 0.5 kB a UAV (0.1 MB at N = 200)
INT64_MAX = 2**63 - 1  # the hand-over's log time is an int64 (and MCAP's a uint64)
Counts = dict[str, dict[str, int]]  # topic -> reason -> messages
CLOSE_TIMEOUT_S = 120.0


class BagProcessError(RuntimeError):
    """The writer process failed; str() is its one-line reason."""


class PipedBagWriter:
    """SplitBagWriter's interface (add_topic, open_first, write, close), written by a child."""

    def __init__(self, bag: Path, split_s: float = SPLIT_S, max_log_ns: int = INT64_MAX,
                 max_bytes: int = MAX_MESSAGE_BYTES):
        if split_s <= 0:
            raise ValueError(f"split duration must be > 0 s, got {split_s}")
        self.bag = Path(bag)
        self.split_s = split_s
        self.topics: dict[str, Topic] = {}
        self._index: dict[str, int] = {}
        self._proc: subprocess.Popen | None = None
        self._fd = -1
        self._parts: list[bytes] = []
        self._size = 0
        self.closed = False
        self.cpu_s: float | None = None  # the child's CPU time from its first file to the finished bag
        self.max_log_ns = min(int(max_log_ns), INT64_MAX)
        self.max_bytes = int(max_bytes)
        self.now_ns = 0  # the receive time: the newest log time written
        self.retimed: Counts = {}  # written at the receive time instead of their stamp
        self.skipped: Counts = {}  # not written
        self.error: str | None = None  # why the child failed (the bag was then repaired at close)

    def add_topic(self, topic: Topic) -> None:
        if self._proc is not None:
            raise RuntimeError("add every topic before the first message")
        self._index[topic.name] = len(self.topics)
        self.topics[topic.name] = topic

    def open_first(self) -> None:
        """Start the child and wait until it has opened the bag's first file."""
        if self._proc is not None or self.closed:
            return
        self._errors = tempfile.TemporaryFile()  # noqa: SIM115 - kept open for the child; a file, not a pipe, so nothing it says can block it
        self._proc = subprocess.Popen([sys.executable, "-m", "uav_sim.records.bag_process"], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._errors)
        self._fd = self._proc.stdin.fileno()
        with contextlib.suppress(OSError):  # a smaller pipe-max-size: the default capacity then
            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, PIPE_BYTES)
        config = json.dumps({"bag": str(self.bag), "split_s": self.split_s,
                             "topics": [asdict(t) for t in self.topics.values()]}).encode()
        self._send(struct.pack("<I", len(config)) + config)
        self._expect("ready", START_TIMEOUT_S)

    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        """Hand one message over at log time t_ns (the receive time if t_ns is not a valid one)."""
        if self.closed:
            return
        if self._proc is None:
            self.open_first()
        if self.error is not None or len(data) > self.max_bytes:
            _count(self.skipped, topic, "writer_failed" if self.error is not None else "oversize")
            return
        if not 0 <= t_ns <= self.max_log_ns:
            _count(self.retimed, topic, "negative_stamp" if t_ns < 0 else "future_stamp")
            t_ns = self.now_ns
        self.now_ns = max(self.now_ns, t_ns)
        self._parts.append(_HEAD.pack(self._index[topic], t_ns, len(data)))
        self._parts.append(data)
        self._size += len(data) + _HEAD.size
        if self._size >= FLUSH_BYTES:
            self.flush()

    def write_stamped(self, topic: str, messages: Sequence[bytes], stamp_at: int) -> int:
        """write() each of `messages` at the log time of its CDR header stamp, which starts at
        byte `stamp_at` (the recorder's batches of same-process messages: one call, not one a
        message). Returns how many could not be written as they came for what they hold (retimed,
        or skipped as oversized or stampless; not those a failed writer process lost)."""
        if self.closed or not messages:
            return 0
        if self._proc is None:
            self.open_first()
        index, head, stamp, parts = self._index[topic], _HEAD.pack, _STAMP.unpack_from, self._parts
        size, now, limit, max_bytes, end = self._size, self.now_ns, self.max_log_ns, self.max_bytes, stamp_at + 8
        odd = 0
        for data in messages:
            n = len(data)
            if end <= n <= max_bytes and self.error is None:
                sec, nsec = stamp(data, stamp_at)
                t = sec * 1_000_000_000 + nsec
                if 0 <= t <= limit and nsec < 1_000_000_000:
                    if t > now:
                        now = t
                    parts.append(head(index, t, n))
                    parts.append(data)
                    size += n + _HEAD.size
                    continue
            self._size, self.now_ns = size, now
            odd += self._odd(topic, data, stamp_at)  # counted, then written at the receive time or skipped
            size = self._size
        self._size, self.now_ns = size, now
        if size >= FLUSH_BYTES:
            self.flush()
        return odd

    def _odd(self, topic: str, data: bytes | memoryview, stamp_at: int) -> bool:
        """A message write_stamped cannot write as it is: why, and write() it at the receive time.
        False if only the writer process's failure kept it out."""
        if self.error is not None or len(data) > self.max_bytes:
            self.write(topic, 0, data)  # counts it as skipped
            return self.error is None
        if len(data) < stamp_at + 8:  # no message of the topic's type: not even its stamp is there
            _count(self.skipped, topic, "no_stamp")
            return True
        sec, nsec = _STAMP.unpack_from(data, stamp_at)
        t = sec * 1_000_000_000 + nsec
        reason = "negative_stamp" if t < 0 else "future_stamp" if t > self.max_log_ns else "bad_nanosec"
        _count(self.retimed, topic, reason)
        self.write(topic, self.now_ns, data)
        return True

    def flush(self) -> None:
        """Send what is buffered (blocks while the pipe is full); a dead child: counted, not raised."""
        if self._parts:
            blob = b"".join(self._parts)
            self._parts.clear()
            self._size = 0
            if self.error is not None:
                self._count_lost(blob)
                return
            try:
                self._send(blob)
            except BagProcessError as exc:
                self.error = str(exc)
                self._count_lost(blob)

    def _count_lost(self, blob: bytes) -> None:
        """Count the messages of a hand-over that did not reach the child as writer_failed."""
        names, at = list(self.topics), 0
        while at + _HEAD.size <= len(blob):
            index, _, length = _HEAD.unpack_from(blob, at)
            at += _HEAD.size + length
            if index != _CLOSE:
                _count(self.skipped, names[index], "writer_failed")

    def close(self) -> None:
        """Send the rest and a close frame; wait until the child has finished the bag (idempotent).

        A child that failed or fails here: the bag is repaired from its complete chunks and
        `error` says why; close() itself does not raise."""
        if self.closed:
            return
        self.closed = True
        if self._proc is None:
            return
        self._parts.append(_HEAD.pack(_CLOSE, 0, 0))
        self.flush()
        if self.error is None:
            try:
                self._proc.stdin.close()
                cpu, _, refused = self._expect("closed", CLOSE_TIMEOUT_S).partition(" ")
                self.cpu_s = float(cpu or 0.0)
                for topic, reasons in (json.loads(refused) if refused else {}).items():
                    for reason, n in reasons.items():
                        _count(self.skipped, topic, reason, n)
                self._proc.wait(timeout=CLOSE_TIMEOUT_S)
            except (BagProcessError, OSError, ValueError, subprocess.TimeoutExpired) as exc:
                self.error = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if self.error is not None:
            self._salvage()

    def _salvage(self) -> None:
        """The child failed: end it, then finish the bag from the chunks it wrote whole."""
        with contextlib.suppress(OSError):
            self._proc.stdin.close()
        try:
            self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        try:
            report = recover(self.bag)
            self.error += f"; bag repaired from its complete chunks ({report.messages} messages)"
        except (ValueError, OSError) as exc:  # nothing readable: an empty bag, still a closed one
            write_metadata(self.bag, [], self.topics)
            self.error += f"; {exc}"

    def _send(self, blob: bytes) -> None:
        view = memoryview(blob)
        try:
            while view:
                view = view[os.write(self._fd, view):]
        except BrokenPipeError:
            raise BagProcessError(f"the bag writer process ended early: {self._reason()}") from None

    def _expect(self, word: str, timeout: float) -> str:
        """Wait for the child's line `word [rest]`; returns the rest."""
        out = self._proc.stdout
        ready, _, _ = select.select([out], [], [], timeout)
        line = out.readline().decode(errors="replace").strip() if ready else ""
        said, _, rest = line.partition(" ")
        if said != word:
            if not ready:
                self._proc.kill()
            raise BagProcessError(f"the bag writer process did not say '{word}': {line or self._reason()}")
        return rest

    def _reason(self) -> str:
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            return "it does not answer"
        self._errors.seek(0)
        err = self._errors.read().decode(errors="replace").strip().splitlines()
        return err[-1][:300] if err else f"exit code {self._proc.returncode}"


def _count(counts: Counts, topic: str, reason: str, n: int = 1) -> None:
    per_topic = counts.setdefault(topic, {})
    per_topic[reason] = per_topic.get(reason, 0) + n


def _read_exactly(stream: BinaryIO, n: int) -> bytes | None:
    data = stream.read(n)
    return data if len(data) == n else None


def serve(stream: BinaryIO, say: BinaryIO) -> int:
    """The child: the config, then frames until a close frame (0) or the end of the pipe (3)."""
    head = _read_exactly(stream, 4)
    if head is None:
        return 3
    config = json.loads(_read_exactly(stream, struct.unpack("<I", head)[0]))
    topics = [Topic(**t) for t in config["topics"]]
    names = [t.name for t in topics]
    writer = SplitBagWriter(Path(config["bag"]), float(config["split_s"]))
    for t in topics:
        writer.add_topic(t)
    writer.open_first()
    say.write(b"ready\n")
    say.flush()
    cpu0 = time.process_time()
    refused: Counts = {}  # messages the writer refused, per topic and exception: skipped
    if not _write_frames(stream, writer, names, refused):
        return 3  # the recorder's process is gone: leave the bag as its crash would
    try:
        writer.close()
    except Exception as exc:  # the recorder repairs the bag (recover) when told so
        say.write(f"failed to finish the bag: {type(exc).__name__}: {exc}".replace("\n", " ").encode() + b"\n")
        say.flush()
        return 1
    say.write(f"closed {time.process_time() - cpu0:.3f} {json.dumps(refused)}\n".encode())
    say.flush()
    return 0


def _write_frames(stream: BinaryIO, writer: SplitBagWriter, names: list[str], refused: Counts) -> bool:
    """Write frames until a close frame (True) or the end of the pipe (False); a message the
    writer refuses is counted in `refused` and the next one written."""
    size = _HEAD.size
    while True:
        frame = _read_exactly(stream, size)
        if frame is None:
            return False
        index, t_ns, length = _HEAD.unpack(frame)
        if index == _CLOSE:
            return True
        data = _read_exactly(stream, length)
        if data is None:
            return False
        try:
            writer.write(names[index], t_ns, data)
        except Exception as exc:  # whatever it is, it must not end the bag
            _count(refused, names[index] if index < len(names) else "?", type(exc).__name__)


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the recorder closes the bag; a crash ends the pipe
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        return serve(sys.stdin.buffer, sys.stdout.buffer)
    except Exception as exc:  # one line for the recorder's error message, not a traceback
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
