"""Recorder node: every project topic, as serialized messages, into a crash-safe MCAP bag.

The bag directory holds metadata.yaml, zstd-chunked `<bag>_<i>.mcap` files of `split_s`
seconds of mission time each (uav_sim.records.splitbag: chunks reach the disk as they fill, so a
SIGKILL loses at most the open chunk, the last 32 KiB not yet handed to the writer
process, uav_sim.records.bag_process, and the same-process messages of the drain or realtime
tick in progress, taken in batches; `uav-formation bag recover` repairs such a bag),
with the message definitions and offered QoS of every topic, and scenario.yaml, the
resolved scenario the mission ran, so a bag scores on its own. Log times are the
messages' header stamps (mission time k dt), as `ros2 bag record --use-sim-time` would
write them. A stamp outside the mission (negative, after its end plus STAMP_SLACK_S, a
nanosec of 1e9 or more) is replaced by the receive time, and a message over
MAX_MESSAGE_BYTES is skipped; the report counts both per topic and reason (`retimed`,
`skipped`). A bag writer that fails does not end the mission: its bag is repaired at close
and the report's health says why (uav_sim.records.bag_process). The bag also gets /tf, made
from the states and references the recorder takes (uav_sim.records.transforms_bag).
"""

from __future__ import annotations

import shutil
import struct
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rosbags.typesys import Stores, get_typestore

from uav_msgs_py import cdr, convert, odometry_frames
from uav_msgs_py.qos import qos_for
from uav_msgs_py.topics import MARKERS, RECORDER_NODE, RECORDER_PROGRESS, expected_messages, recorded_through, ros_name
from uav_sim.core.plan import topic_types
from uav_sim.records.bag_checks import VALUE_REASONS, check_serialized, kind_of
from uav_sim.records.bag_process import PipedBagWriter
from uav_sim.records.gaps import accepted_gaps, dropped_topic_done, held_or_bad, is_skip, write_gaps
from uav_sim.records.splitbag import SPLIT_S, Topic
from uav_sim.records.transforms_bag import STAMP_OFFSET, TF_QOS, TF_TOPIC, TF_TYPE, TransformsOfMessages
from uav_sim.ros.nodes.node_params import mission_parameters
from uav_sim.ros.transport import intra_process
from uav_sim.ros.transport.intra_process import raw_publisher, raw_subscription
from uav_sim.ros.transport.message_types import message_class
from uav_sim.ros.transport.qos_profiles import profile_for

SCENARIO_FILE = "scenario.yaml"
STAMP_SLACK_S = 1.0  # a log time may be this much after the mission's last step; later ones are absurd
_STAMP = struct.Struct("<iI")
# what the live graph offers for a duration left at its default (rclpy's Infinite, RMW_DURATION_INFINITE
# {9223372036, 854775807}), and so what rosbag2 records from the discovered endpoints (qos.cpp writes sec, nsec)
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


def bag_qos(topic: str, steps: int | None = None) -> list[dict[str, Any]]:
    """rosbag2's form of the QoS the project offers on a topic (offered_qos_profiles)."""
    q = qos_for(topic, steps)
    return [{"avoid_ros_namespace_conventions": False, "deadline": dict(_INFINITE), "depth": q.depth,
             "durability": q.durability, "history": q.history, "lifespan": dict(_INFINITE),
             "liveliness": "automatic", "liveliness_lease_duration": dict(_INFINITE), "reliability": q.reliability}]


def stamp_offset(topic: str) -> int:
    """Byte offset of the header stamp in a serialized project message of `topic` (header_stamp_ns)."""
    return 8 if topic in (MARKERS, TF_TOPIC) else 4  # after a sequence length: the first element's header


def header_stamp_ns(data: bytes | memoryview, topic: str = "") -> int:
    """Stamp of a serialized project message: every type starts with a builtin Time (the
    marker array with its first marker's header, after the sequence length).

    CDR: 4-byte encapsulation header, then int32 sec, uint32 nanosec (little endian for
    the 0x0001 encapsulation every Fast DDS on x86/arm writes).
    """
    offset = stamp_offset(topic)
    if len(data) < offset + 8:
        return 0
    sec, nsec = _STAMP.unpack_from(data, offset)
    return sec * 1_000_000_000 + nsec


class RecorderNode(Node):
    role = "recorder"

    def __init__(self, name: str = RECORDER_NODE, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.scenario, self.mode, scenario_file = mission_parameters(self)
        self.dt_ns = convert.dt_ns(self.scenario.dt)
        odometry_frames.warm_up()  # its state checks decode: compiled now, not at the first message
        self.declare_parameter("bag", "")
        self.declare_parameter("split_s", SPLIT_S)
        self.bag = Path(self.get_parameter("bag").value)
        self.topics = topic_types(self.scenario, self.mode)
        self._open_bag(scenario_file)
        self.counts = {t: 0 for t in self.topics}
        # topics with one owner: messages from anyone else are recorded (evidence) but do not
        # count towards a complete bag
        from uav_msgs_py.topics import CLOCK, DIAGNOSTICS, MARKERS, expected_sender

        self._owner = {t: expected_sender(t) for t in self.topics if t not in (CLOCK, DIAGNOSTICS, MARKERS)}
        self._owner_id = {t: o.encode() for t, o in self._owner.items()}  # as header.frame_id bytes
        self.taps: dict[str, Any] = {}  # topic -> a same-process reader of it (the formation view)
        self._kind = {t: kind_of(t) for t in self._owner}
        self._readers = {t: cdr.VectorReader() for t in self._owner}
        # the steps each owned topic holds: a step counts once (first wins, as read_bag reads it)
        self._filled = {t: bytearray(self.scenario.steps + 1) for t in self._owner}
        self.foreign: dict[str, int] = {}
        # steps whose owner sent only bad values (its consensus blew up): there, as NaN in read_bag, so
        # they complete the topic; waiting for a good one that never comes timed the mission out
        self._bad_values: dict[str, set[int]] = {t: set() for t in self._owner}
        self.foreign_reasons: dict[str, dict[str, int]] = {}  # topic -> why it did not count -> count
        self.dropped: set[str] = set()  # nodes the clock gave up on, or that died: their topics end early
        from uav_sim.ros.nodes.node_params import rejoin_schedule

        self.rejoin_at = rejoin_schedule(self)  # the nodes a respawn brings back: theirs end at the last step
        if self.mode == "lockstep":
            from std_msgs.msg import String

            from uav_msgs_py.topics import DROPPED

            self.create_subscription(String, ros_name(DROPPED), self._on_dropped, profile_for(DROPPED))
        self._subscribe_topics()
        self.closed = False
        # lockstep: tell the clock how far the bag is, so reliable history never overflows
        self.progress_pub = None
        self._received = 0
        self._progress_k = -1
        if self.mode == "lockstep":
            from rosgraph_msgs.msg import Clock

            self.progress_pub = raw_publisher(self, Clock, RECORDER_PROGRESS,
                                              profile_for(RECORDER_PROGRESS, self.scenario.steps))
        self._count_levels()

    def _open_bag(self, scenario_file: str | Path) -> None:
        """Start the bag: its writer, one entry per topic, and the scenario file beside the chunks."""
        typestore = get_typestore(Stores.ROS2_JAZZY)
        # the files are written by a child process (uav_sim.records.bag_process), on another core
        end_ns = self.scenario.steps * convert.dt_ns(self.scenario.dt) + int(STAMP_SLACK_S * 1e9)
        self.writer = PipedBagWriter(self.bag, float(self.get_parameter("split_s").value), max_log_ns=end_ns)
        for topic, type_name in self.topics.items():
            msgdef, _ = typestore.generate_msgdef(type_name, ros_version=2)
            self.writer.add_topic(Topic(topic, type_name, msgdef, typestore.hash_rihs01(type_name),
                                        bag_qos(topic, self.scenario.steps)))
        msgdef, _ = typestore.generate_msgdef(TF_TYPE, ros_version=2)
        self.writer.add_topic(Topic(TF_TOPIC, TF_TYPE, msgdef, typestore.hash_rihs01(TF_TYPE), TF_QOS))
        self._transforms = TransformsOfMessages(self.scenario.n)  # /tf, only in the bag
        self.writer.open_first()  # every mission's stamps start at t = 0; makes the bag directory
        shutil.copyfile(scenario_file, self.bag / SCENARIO_FILE)

    def _subscribe_topics(self) -> None:
        """One raw subscription per recorded topic.

        Same-process messages (intra-process delivery) wait in a list per topic, appended to
        without a Python call, and are recorded in batches after each drain (_take_local).
        """
        self._record_subs = []
        self._local: list[tuple[str, list[bytes]]] = []
        for topic, type_name in self.topics.items():
            batch: list[bytes] = []
            self._local.append((topic, batch))
            self._record_subs.append(raw_subscription(
                self, message_class(type_name), topic, lambda data, t=topic: self._on_message(t, data),
                profile_for(topic, self.scenario.steps), local=batch.append))
        bus = intra_process.bus()
        if bus is not None:
            bus.after_drain(self._take_local)

    def _on_message(self, topic: str, data: bytes) -> None:
        """A message from DDS: anyone may have sent it, so it counts (and is drawn) only when
        read_bag would take it: the owner's name, a step of the mission not held yet, values
        the nodes accept (records.bag_checks.check_serialized). The others are foreign:
        recorded as evidence and counted per reason, so a second publisher can neither fill
        up the count of a topic nor hide a step its owner did not send.

        One the writer could not take as it came (an absurd stamp: retimed; oversized:
        skipped) is no owner's either: counted by the writer and as foreign, never drawn."""
        if self.closed:
            return
        odd = self.writer.write_stamped(topic, (data,), stamp_offset(topic))  # checks stamp and size
        kind = self._kind.get(topic)
        reason = k = None
        if odd:
            reason = "not_written_as_sent"
        elif kind is not None:
            filled = self._filled[topic]
            reason, k = check_serialized(data, kind, self._owner_id[topic], self.dt_ns, self.scenario.steps,
                                         filled.__getitem__, self._readers[topic])
        if reason is not None:
            if reason in VALUE_REASONS and k is not None and 0 <= k <= self.scenario.steps:
                self._bad_values[topic].add(k)
            self.foreign[topic] = self.foreign.get(topic, 0) + 1
            per_topic = self.foreign_reasons.setdefault(topic, {})
            per_topic[reason] = per_topic.get(reason, 0) + 1
            return  # recorded as evidence; neither counted nor drawn
        if k is not None:
            self._filled[topic][k] = 1
        tap = self.taps.get(topic)
        if tap is not None:
            tap(data)
        transform = self._transforms.of(topic, data)
        if transform is not None:
            self.writer.write_stamped(TF_TOPIC, (transform,), STAMP_OFFSET)
        self._count(topic, data)

    def _take_local(self) -> None:
        """Record the messages handed over in this process since the last call.

        They come from this process's nodes, each publishing its own topics with its name as
        frame_id (cdr writers), so the owner check of DDS messages is not needed; but a step
        a second publisher's message filled already (_on_message) does not count twice."""
        if self.closed:
            return
        for topic, batch in self._local:
            if not batch:
                continue
            self.writer.write_stamped(topic, batch, stamp_offset(topic))
            filled = self._filled.get(topic)
            if filled is not None:
                batch[:] = self._new_steps(filled, batch)
            transforms = self._transforms.of_batch(topic, batch)
            if transforms:
                self.writer.write_stamped(TF_TOPIC, transforms, STAMP_OFFSET)
            tap = self.taps.get(topic)
            if tap is not None:
                for data in batch:
                    tap(data)
            if self.progress_pub is not None:
                for data in batch:  # lockstep progress
                    self._count(topic, data)
            else:
                self.counts[topic] += len(batch)
                self._received += len(batch)
            batch.clear()

    def _count(self, topic: str, data: bytes) -> None:
        count = self.counts[topic] = self.counts[topic] + 1
        self._received += 1
        if self.progress_pub is not None and topic in self._levels_of:
            # progress can only move when the last topic at the lowest level moves up
            old = self._levels_of[topic]
            self._levels_of[topic] = recorded_through(topic, count)
            self._at_level[self._levels_of[topic]] += 1
            self._at_level[old] -= 1
            if not self._at_level[old]:
                del self._at_level[old]
                if old <= self._progress_k + 1:
                    self.publish_progress()

    def _new_steps(self, filled: bytearray, batch: list[bytes]) -> list[bytes]:
        """The messages of a same-process batch whose steps were not held yet (marked held now)."""
        fresh, dt_ns, unpack = [], self.dt_ns, _STAMP.unpack_from
        for data in batch:
            sec, nsec = unpack(data, 4)
            k = (sec * 1_000_000_000 + nsec) // dt_ns
            if 0 <= k < len(filled) and not filled[k]:
                filled[k] = 1
                fresh.append(data)
        return fresh

    def _count_levels(self) -> None:
        """Step each topic that still counts (its owner was not dropped) is recorded through."""
        from collections import Counter

        self._levels_of = {t: recorded_through(t, c) for t, c in self.counts.items()
                           if self._owner.get(t) not in self.dropped}
        self._at_level = Counter(self._levels_of.values())  # level -> topics at it (no zeros)

    def publish_progress(self) -> None:
        k = min(self._at_level, default=self.scenario.steps)  # levels with topics at them
        if k > self._progress_k:
            self._progress_k = k
            self.progress_pub.publish(cdr.encode_clock(k * self.dt_ns))

    def matched(self) -> bool:
        if self.progress_pub is not None and self.progress_pub.get_subscription_count() < 1:
            return False
        return all(s.get_publisher_count() >= 1 for s in self._record_subs)

    def _on_dropped(self, msg: Any) -> None:
        from uav_sim.ros.nodes.mission_node import parse_dropped

        self.drop(parse_dropped(msg)[1])

    def drop(self, nodes: set[str]) -> None:
        """These nodes are out of the mission: their topics end early and stop counting."""
        if nodes <= self.dropped:
            return
        self.dropped |= nodes
        self._count_levels()
        if self.progress_pub is not None:
            self.publish_progress()  # the dropped node's topics no longer hold the clock back

    def _ends_early(self, topic: str) -> bool:
        """A dropped node's topic, which ends where the node died, whatever it holds (in realtime a
        starved recorder can lose the last samples of a writer that dies, and those in between it
        took no more: the topic then had holes and was waited for until the mission timed out); but
        one a respawn brings back ends only at the last step, or the bag could close before the
        respawned node's last messages came."""
        owner = self._owner.get(topic)
        if owner not in self.dropped:
            return False
        return dropped_topic_done(self._filled[topic]) if owner in self.rejoin_at else True

    def complete(self) -> bool:
        """Every topic holds every message of a whole mission (but those of dropped nodes, and the
        steps a node skipped when it rejoined after a pause)."""
        self._take_local()
        from uav_msgs_py.topics import DIAGNOSTICS

        steps, n = self.scenario.steps, self.scenario.n
        short = [t for t, c in self.counts.items() if c < expected_messages(t, steps, n)
                 and not (self.dropped and self._ends_early(t)) and not self._held_or_bad(t)]
        if not short:
            return True
        owned = [t for t in short if t != DIAGNOSTICS]
        if not all(self._skipped_only(t) for t in owned):
            return False
        # only the diagnostics short: they have no fixed count once a node dropped out or skipped steps
        return bool(owned or self.dropped)

    def _held_or_bad(self, topic: str) -> bool:
        bad, filled = self._bad_values.get(topic), self._filled.get(topic)
        return bool(bad) and filled is not None and held_or_bad(filled, bad)

    def _skipped_only(self, topic: str) -> bool:
        """realtime: a UAV topic that holds its owner's last step and misses only what a rejoin
        after a pause skips (records.gaps.is_skip); never in lockstep, whose clock waits for every step."""
        filled = self._filled.get(topic)
        return (self.mode == "realtime" and filled is not None and filled[-1] == 1
                and self._owner[topic].startswith("uav_") and is_skip(filled))  # filled[-1]: cheap first

    def gaps(self) -> dict[str, list[tuple[int, int]]]:
        """node -> the steps it did not publish, for the nodes whose gaps are accepted (records.gaps)."""
        return accepted_gaps(self._filled, self._owner, self.dropped, self.mode == "realtime")

    def close(self) -> None:
        """Finish the bag (idempotent): chunk index, summary, metadata.yaml."""
        if not self.closed:
            self._take_local()
            self.closed = True
            self.writer.close()
            try:
                write_gaps(self.bag, self.gaps())  # what lets `score` read a fault's bag offline
            except OSError as exc:
                self.get_logger().error(f"cannot write {self.bag}/gaps.yaml: {exc}")

    def report(self) -> dict[str, Any]:
        """What was recorded; retimed / skipped: messages not written as they came (topic -> reason
        -> count); a failed bag writer makes the recorder unhealthy, with its reason."""
        self._take_local()
        w = self.writer
        out = {"node": self.get_name(), "role": self.role, "bag": str(self.bag), "recorded": dict(self.counts),
               "foreign": dict(self.foreign), "foreign_reasons": {t: dict(r) for t, r in self.foreign_reasons.items()},
               "dropped": sorted(self.dropped),
               "retimed": {t: dict(r) for t, r in w.retimed.items()},
               "skipped": {t: dict(r) for t, r in w.skipped.items()},
               "bag_writer_cpu_s": w.cpu_s}  # the writer process's, not in process_cpu_s
        if w.error is not None:
            out["health"] = {"healthy": False, "reasons": [f"bag writer failed: {w.error}"]}
        return out
