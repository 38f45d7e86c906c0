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
from dataclasses import asdict
from pathlib import Path
from typing import BinaryIO

from uav_sim.records.splitbag import SPLIT_S, SplitBagWriter, Topic

FLUSH_BYTES = 32 * 1024  # what the recorder buffers before a write to the pipe
PIPE_BYTES = 1 << 20  # the pipe's capacity (Linux F_SETPIPE_SZ): a slow disk blocks the sender later
_HEAD = struct.Struct("<HqI")  # topic index, log time (ns), length of the serialized message
_CLOSE = 0xFFFF
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec (little-endian CDR)
_F_SETPIPE_SZ = 1031
START_TIMEOUT_S = 30.0
CLOSE_TIMEOUT_S = 120.0


class BagProcessError(RuntimeError):
    """The writer process failed; str() is its one-line reason."""


class PipedBagWriter:
    """SplitBagWriter's interface (add_topic, open_first, write, close), written by a child."""

    def __init__(self, bag: Path, split_s: float = SPLIT_S):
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
        if self.closed:
            return
        if self._proc is None:
            self.open_first()
        self._parts.append(_HEAD.pack(self._index[topic], t_ns, len(data)))
        self._parts.append(data)
        self._size += len(data) + _HEAD.size
        if self._size >= FLUSH_BYTES:
            self.flush()

    def write_stamped(self, topic: str, messages: list[bytes], stamp_at: int) -> None:
        """write() each of `messages` at the log time of its CDR header stamp, which starts at
        byte `stamp_at` (the recorder's batches of same-process messages: one call, not one a
        message)."""
        if self.closed or not messages:
            return
        if self._proc is None:
            self.open_first()
        index, head, stamp, parts = self._index[topic], _HEAD.pack, _STAMP.unpack_from, self._parts
        size = self._size
        for data in messages:
            sec, nsec = stamp(data, stamp_at)
            parts.append(head(index, sec * 1_000_000_000 + nsec, len(data)))
            parts.append(data)
            size += len(data) + _HEAD.size
        self._size = size
        if size >= FLUSH_BYTES:
            self.flush()

    def flush(self) -> None:
        """Send what is buffered (blocks while the pipe is full)."""
        if self._parts:
            blob = b"".join(self._parts)
            self._parts.clear()
            self._size = 0
            self._send(blob)

    def close(self) -> None:
        """Send the rest and a close frame; wait until the child has finished the bag (idempotent)."""
        if self.closed:
            return
        self.closed = True
        if self._proc is None:
            return
        self._parts.append(_HEAD.pack(_CLOSE, 0, 0))
        self.flush()
        self._proc.stdin.close()
        self.cpu_s = float(self._expect("closed", CLOSE_TIMEOUT_S) or 0.0)
        self._proc.wait(timeout=CLOSE_TIMEOUT_S)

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
    size = _HEAD.size
    while True:
        frame = _read_exactly(stream, size)
        if frame is None:
            return 3  # the recorder's process is gone: leave the bag as its crash would
        index, t_ns, length = _HEAD.unpack(frame)
        if index == _CLOSE:
            writer.close()
            say.write(f"closed {time.process_time() - cpu0:.3f}\n".encode())
            say.flush()
            return 0
        data = _read_exactly(stream, length)
        if data is None:
            return 3
        writer.write(names[index], t_ns, data)


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the recorder closes the bag; a crash ends the pipe
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        return serve(sys.stdin.buffer, sys.stdout.buffer)
    except (OSError, ValueError, KeyError) as exc:
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
