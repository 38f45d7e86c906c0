"""`uav-formation bag play`: publish a recorded mission back onto its topics, as `ros2 bag play` does.

Every recorded message goes out as it was recorded (its serialized bytes: no decode, no
re-encode) on its topic, with the QoS its publisher offered (the bag's `offered_qos_profiles`:
reliability, durability, history and depth), in log-time order, spaced by the log times
divided by `rate`. So Foxglove, RViz or a node of yours hears the mission again. A
subscriber that matches late misses what went out before, as with ros2 bag play; `delay`
gives discovery time first, and `wait_for` holds the first message until every played topic
has that many matched subscribers (a script that starts its own listener needs no guess).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any


def recorded_profile(offered: Sequence[Any]) -> Any:
    """The rclpy QoSProfile of a topic's first recorded offer (an offered_qos_profiles entry: rosbags'
    Qos, or the mapping of metadata.yaml); an absent or odd entry gives rosbag2's default offer
    (reliable, volatile, keep last 10)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    q = offered[0] if offered else None

    def get(key: str) -> Any:
        value = q.get(key) if isinstance(q, dict) else getattr(q, key, None)
        return getattr(value, "name", value)  # rosbags' enums by name ("KEEP_LAST"), yaml's strings as they are

    def policy(enum: Any, key: str, default: Any) -> Any:
        value = get(key)
        return enum[value.upper()] if isinstance(value, str) and value.upper() in enum.__members__ else default

    depth = get("depth")
    depth = depth if isinstance(depth, int) and 0 < depth <= 100_000 else 10
    return QoSProfile(history=policy(HistoryPolicy, "history", HistoryPolicy.KEEP_LAST), depth=depth,
                      reliability=policy(ReliabilityPolicy, "reliability", ReliabilityPolicy.RELIABLE),
                      durability=policy(DurabilityPolicy, "durability", DurabilityPolicy.VOLATILE))


def play(bag: str | Path, rate: float = 1.0, loop: bool = False, delay_s: float = 0.0,
         topics: Sequence[str] = (), domain: int | None = None,
         progress: Callable[[int], None] | None = None, wait_for: int = 0,
         skipped: Callable[[str, str], None] | None = None) -> int:
    """Publish the bag's messages (only `topics`, if given) at `rate` times their recorded pace, once
    or, with `loop`, until interrupted; the number published. ValueError for a bag it cannot read.

    A topic whose message type is not installed here (the bag's /tf: PyPI has no tf2_msgs) is
    left out and named to `skipped(topic, type)`, unless `topics` asks for it (ValueError)."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    bag = Path(bag)
    if not (bag / "metadata.yaml").is_file():
        raise ValueError(f"{bag}: not a bag directory (no metadata.yaml)")
    try:
        with AnyReader([bag]) as reader:
            conns = [c for c in reader.connections if not topics or c.topic in topics]
            if topics and not conns:
                raise ValueError(f"{bag}: none of {', '.join(topics)} is in the bag")
            classes = {c.id: _message_class(c, required=bool(topics)) for c in conns}  # before any ROS
            for c in conns:
                if classes[c.id] is None and skipped is not None:
                    skipped(c.topic, c.msgtype)
            conns = [c for c in conns if classes[c.id] is not None]
            return _publish(reader, conns, classes, rate, loop, delay_s, domain, progress, wait_for)
    except (AnyReaderError, OSError) as exc:
        raise ValueError(f"{bag}: cannot play the bag ({type(exc).__name__}: {exc})") from None


def _message_class(conn: Any, required: bool = True) -> type | None:
    from uav_sim.ros.transport.message_types import message_class

    try:
        return message_class(conn.msgtype)
    except (ImportError, AttributeError, ValueError):
        if not required:
            return None
        raise ValueError(f"{conn.topic}: message type {conn.msgtype} is not installed here") from None


def _publish(reader: Any, conns: list, classes: dict[int, type], rate: float, loop: bool, delay_s: float,
             domain: int | None, progress: Callable[[int], None] | None, wait_for: int = 0) -> int:
    """Publish the connections' messages on a node of its own context; the number published."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("uav_formation_bag_play", context=context)
    sent = 0
    try:
        pubs = {c.id: node.create_publisher(classes[c.id], c.topic,
                                            recorded_profile(getattr(c.ext, "offered_qos_profiles", None) or []))
                for c in conns}
        while any(p.get_subscription_count() < wait_for for p in pubs.values()):
            time.sleep(0.02)  # matching is DDS discovery's work, in its own threads: no spin needed
        time.sleep(max(0.0, delay_s))
        while True:
            start_wall, first = time.monotonic(), None
            for conn, t_ns, raw in reader.messages(connections=conns):
                first = t_ns if first is None else first
                wait = start_wall + (t_ns - first) / 1e9 / rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                pubs[conn.id].publish(bytes(raw))  # serialized: rclpy publishes the bytes as they are
                sent += 1
                if progress is not None:
                    progress(sent)
            if not loop:
                return sent
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
