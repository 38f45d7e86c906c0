"""`topic info`, `topic echo`, `topic hz` and `topic bw` on a live mission, printed in the ros2 CLI's shapes."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from uav_sim.config.scenario import ConfigError
from uav_sim.ros.introspect.inspector import DISCOVERY_LIMIT_S, INSPECT_NODE, Inspector, topic_type


def message_to_data(msg: Any) -> Any:
    """A rclpy message as plain Python (dicts in field order, lists), for YAML output."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: message_to_data(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [message_to_data(x) for x in msg]
    if isinstance(msg, float) and not math.isfinite(msg):
        return str(msg)
    return msg


def field_of(data: Any, path: str | None) -> Any:
    """data['a']['b'] for path 'a.b' (list items by index: 'position.0')."""
    if not path:
        return data
    for part in path.split("."):
        if isinstance(data, dict) and part in data:
            data = data[part]
        elif isinstance(data, list) and part.lstrip("-").isdigit() and -len(data) <= int(part) < len(data):
            data = data[int(part)]
        else:
            raise ConfigError("--field", "", f"no field {path!r} in this message (at {part!r})")
    return data


def to_yaml(data: Any) -> str:
    if not isinstance(data, (dict, list)):
        return f"{data}\n"
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=1000)


def qos_lines(qos: Any) -> list[str]:
    def name(policy: Any) -> str:
        return policy.name.upper()

    def duration(d: Any) -> str:
        ns = d.nanoseconds
        return "Infinite" if ns >= 0x7FFFFFFFFFFFFFFF or ns == 0x7FFFFFFF * 10**9 + 0x7FFFFFFF or ns <= 0 \
            else f"{ns} nanoseconds"

    return ["QoS profile:",
            f"  Reliability: {name(qos.reliability)}",
            f"  History (Depth): {name(qos.history)} ({qos.depth})",
            f"  Durability: {name(qos.durability)}",
            f"  Lifespan: {duration(qos.lifespan)}",
            f"  Deadline: {duration(qos.deadline)}",
            f"  Liveliness: {name(qos.liveliness)}",
            f"  Liveliness lease duration: {duration(qos.liveliness_lease_duration)}"]


def topic_info(insp: Inspector, topic: str, verbose: bool, wait: float = DISCOVERY_LIMIT_S) -> list[str]:
    node = insp.node
    type_name = topic_type(insp, topic, wait)
    pubs = insp.settle(lambda: len(node.get_publishers_info_by_topic(topic)))
    subs = insp.settle(lambda: len([i for i in node.get_subscriptions_info_by_topic(topic)
                                    if i.node_name != INSPECT_NODE]))
    out = [f"Type: {type_name}", "", f"Publisher count: {pubs}", ""]
    if verbose:
        for info in node.get_publishers_info_by_topic(topic):
            out += _endpoint_lines(info) + [""]
    out += [f"Subscription count: {subs}", ""]
    if verbose:
        for info in node.get_subscriptions_info_by_topic(topic):
            if info.node_name == INSPECT_NODE:
                continue
            out += _endpoint_lines(info) + [""]
    return out


def _endpoint_lines(info: Any) -> list[str]:
    gid = ".".join(f"{b:02x}" for b in info.endpoint_gid)
    return [f"Node name: {info.node_name}", f"Node namespace: {info.node_namespace}",
            f"Topic type: {info.topic_type}", f"Topic type hash: {info.topic_type_hash}",
            f"Endpoint type: {info.endpoint_type.name}",
            f"GID: {gid}", *qos_lines(info.qos_profile)]


def _subscription_qos(node: Any, topic: str) -> Any:
    """A QoS that matches every publisher of the topic (reliable only if they all are)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    pubs = node.get_publishers_info_by_topic(topic)
    reliable = bool(pubs) and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
    return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def subscribe(insp: Inspector, topic: str, callback: Callable[[Any], None], wait: float, raw: bool = False) -> Any:
    """A subscription to `topic` once it has a publisher, with a QoS that matches them all (raw: the
    callback gets the serialized bytes)."""
    from uav_sim.ros.transport.message_types import message_class

    node = insp.node
    type_name = topic_type(insp, topic, wait)
    try:
        cls = message_class(type_name)
    except (ImportError, AttributeError, ValueError):
        raise ConfigError(topic, "", f"message type {type_name} is not installed here") from None
    return node.create_subscription(cls, topic, callback, _subscription_qos(node, topic), raw=raw)


def echo(insp: Inspector, topic: str, field: str | None, count: int | None, timeout: float | None,
         write: Callable[[str], None], wait: float = DISCOVERY_LIMIT_S) -> int:
    """Print messages as YAML documents separated by '---'; returns how many were printed."""
    printed = []

    def on_message(msg: Any) -> None:
        if count is not None and len(printed) >= count:
            return
        write(to_yaml(field_of(message_to_data(msg), field)) + "---\n")
        printed.append(1)

    subscribe(insp, topic, on_message, wait)
    deadline = None if timeout is None else time.monotonic() + timeout
    while count is None or len(printed) < count:
        if deadline is not None and time.monotonic() > deadline:
            break
        insp.spin(0.05)
    return len(printed)


@dataclass
class RateWindow:
    """Receive times of the last `window` messages -> ros2-topic-hz statistics."""

    window: int
    times: list[float]

    def add(self, t: float) -> None:
        self.times.append(t)
        if len(self.times) > self.window + 1:
            del self.times[0]

    def stats(self) -> dict[str, float] | None:
        if len(self.times) < 3:
            return None
        periods = np.diff(self.times)
        return {"rate_hz": float(1.0 / periods.mean()), "min_s": float(periods.min()), "max_s": float(periods.max()),
                "std_s": float(periods.std()), "window": int(periods.size + 1)}


def format_rate(st: dict[str, float]) -> str:
    return (f"average rate: {st['rate_hz']:.3f}\n\tmin: {st['min_s']:.3f}s max: {st['max_s']:.3f}s "
            f"std dev: {st['std_s']:.5f}s window: {st['window']}")


def hz(insp: Inspector, topic: str, window: int, duration: float | None, write: Callable[[str], None],
       wait: float = DISCOVERY_LIMIT_S) -> dict[str, float] | None:
    """Print the receive rate every second (like `ros2 topic hz`); returns the last statistics."""
    rates = RateWindow(window, [])
    subscribe(insp, topic, lambda _msg: rates.add(time.monotonic()), wait)
    t0 = time.monotonic()
    next_print = t0 + 1.0
    last = None
    while duration is None or time.monotonic() - t0 < duration:
        insp.spin(0.02)
        if time.monotonic() >= next_print:
            next_print += 1.0
            st = rates.stats()
            if st:
                last = st
                write(format_rate(st) + "\n")
    return rates.stats() or last


@dataclass
class SizeWindow:
    """Receive times and sizes of the last `window` messages -> ros2-topic-bw statistics."""

    window: int
    samples: list[tuple[float, int]]

    def add(self, t: float, size: int) -> None:
        self.samples.append((t, size))
        if len(self.samples) > self.window:
            del self.samples[0]

    def stats(self, now: float) -> dict[str, float] | None:
        """Bytes a second over the window (its sizes over the time since its first message), and the sizes."""
        if len(self.samples) < 2 or now <= self.samples[0][0]:
            return None
        sizes = [n for _, n in self.samples]
        return {"bytes_per_s": sum(sizes) / (now - self.samples[0][0]), "mean": sum(sizes) / len(sizes),
                "min": min(sizes), "max": max(sizes), "n": len(sizes)}


def format_bw(st: dict[str, float]) -> str:
    """As ros2 topic bw prints it: one unit (B, KB or MB, by the rate) for every figure."""
    rate = st["bytes_per_s"]
    unit, scale = ("B", 1.0) if rate < 1000 else ("KB", 1e3) if rate < 1e6 else ("MB", 1e6)

    def f(x: float) -> str:
        return f"{x / scale:.2f} {unit}"
    return (f"{f(rate)}/s from {st['n']} messages\n"
            f"\tMessage size mean: {f(st['mean'])} min: {f(st['min'])} max: {f(st['max'])}")


def bw(insp: Inspector, topic: str, window: int, duration: float | None, write: Callable[[str], None],
       wait: float = DISCOVERY_LIMIT_S) -> dict[str, float] | None:
    """Print the topic's bandwidth every second (like `ros2 topic bw`), from the serialized size of
    each message; returns the last statistics."""
    sizes = SizeWindow(window, [])
    subscribe(insp, topic, lambda data: sizes.add(time.monotonic(), len(data)), wait, raw=True)
    write(f"Subscribed to [{topic}]\n")
    t0 = time.monotonic()
    next_print, last = t0 + 1.0, None
    while duration is None or time.monotonic() - t0 < duration:
        insp.spin(0.02)
        if time.monotonic() >= next_print:
            next_print += 1.0
            st = sizes.stats(time.monotonic())
            if st:
                last = st
                write(format_bw(st) + "\n")
    return last
