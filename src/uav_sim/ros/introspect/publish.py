"""`topic pub TOPIC TYPE [VALUES]` in the shape of `ros2 topic pub`: a message built from YAML
values, published once, N times or at a rate, from a node of its own on the mission's domain.

The values are a YAML mapping of field names (nested for nested messages, lists for arrays
and sequences, a list of mappings for a sequence of messages), as ros2 topic pub takes them;
a field not in the type, or a value of the wrong kind, is one line of error and exit 2. A
message published here is what any other process on the domain could send: the nodes check
it as they check every input (docs/security.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from uav_sim.config.scenario import ConfigError


def parse_values(text: str | None) -> dict[str, Any]:
    """The YAML mapping of field values (empty: the type's defaults)."""
    from uav_sim.config.reader import load_text

    if not text:
        return {}
    data = load_text(text, "values")  # the limits of a scenario file (aliases, depth, size): ConfigError
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError("values", "", f"must be a YAML mapping of field names, got {type(data).__name__}")
    return data


def build_message(cls: type, values: dict[str, Any], path: str = "") -> Any:
    """An instance of message class `cls` with `values` set (recursively); ConfigError names the field.
    rclpy checks each value as it is set (check_fields: Jazzy's messages skip it by default)."""
    msg = cls(check_fields=True)
    slots = dict(zip(msg.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True))
    for key, value in values.items():
        where = f"{path}{key}"
        if key not in slots:
            raise ConfigError("values", where, f"{cls.__module__.split('.')[0]}/msg/{cls.__name__} has no field "
                              f"{key!r} (its fields: {', '.join(slots)})")
        setattr_checked(msg, key, _value(slots[key], value, where), where)
    return msg


def _value(slot: Any, value: Any, where: str) -> Any:
    """A field's value from YAML: a nested message from a mapping, a sequence of messages from a list."""
    from rosidl_parser.definition import AbstractNestedType, BasicType, NamespacedType

    if isinstance(slot, BasicType) and slot.typename in ("octet", "byte") and isinstance(value, int) \
            and 0 <= value <= 255:
        return bytes([value])  # a byte field (DiagnosticStatus.level) from its number, as YAML writes it
    floats = ("float", "double", "long double")
    if isinstance(slot, BasicType) and slot.typename in floats and type(value) is int:
        return float(value)  # YAML's 1 for a float field, as ros2 topic pub takes it
    if isinstance(slot, AbstractNestedType) and isinstance(slot.value_type, BasicType) \
            and slot.value_type.typename in floats and isinstance(value, list):
        return [float(v) if type(v) is int else v for v in value]
    if isinstance(slot, NamespacedType):
        if not isinstance(value, dict):
            raise ConfigError("values", where, f"must be a mapping of {slot.name}'s fields, got {value!r}")
        return build_message(_class_of(slot), value, where + ".")
    if isinstance(slot, AbstractNestedType) and isinstance(slot.value_type, NamespacedType):
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise ConfigError("values", where, f"must be a list of mappings of {slot.value_type.name}'s fields")
        return [build_message(_class_of(slot.value_type), v, f"{where}.{i}.") for i, v in enumerate(value)]
    return value


def _class_of(t: Any) -> type:
    from uav_sim.ros.transport.message_types import message_class

    return message_class("/".join((*t.namespaces, t.name)))


def setattr_checked(msg: Any, key: str, value: Any, where: str) -> None:
    """setattr with rclpy's own type checks, as one line of error."""
    try:
        setattr(msg, key, value)
    except (AssertionError, TypeError, ValueError, OverflowError) as exc:
        detail = str(exc).splitlines()[0][:100] if str(exc) else "wrong kind of value"
        raise ConfigError("values", where, f"{value!r} does not fit this field ({detail})") from None


def publish(node: Any, topic: str, msg: Any, qos: Any, rate_hz: float, times: int | None, wait_for: int,
            write: Callable[[str], None], spin: Callable[[float], None]) -> int:
    """Publish `msg` on `topic` `times` times (None: until interrupted) at `rate_hz`, after `wait_for`
    subscriptions have matched; prints what ros2 topic pub prints. The number published."""
    pub = node.create_publisher(type(msg), topic, qos)
    if wait_for:
        write(f"Waiting for at least {wait_for} matching subscription(s)...\n")
        while pub.get_subscription_count() < wait_for:
            spin(0.05)
    write("publisher: beginning loop\n")
    sent, period, start = 0, 1.0 / rate_hz, time.monotonic()
    while times is None or sent < times:
        pub.publish(msg)
        sent += 1
        write(f"publishing #{sent}: {msg}\n\n")
        if times is not None and sent >= times:
            break
        spin(max(0.0, start + sent * period - time.monotonic()))
    _wait_for_acks(pub, qos)
    spin(0.05)
    return sent


ACK_WAIT_S = 5.0  # how long a reliable publisher waits for its readers to acknowledge before it goes


def _wait_for_acks(pub: Any, qos: Any) -> None:
    """A reliable writer keeps its samples until every matched reader has them: a reader that had
    not yet matched the writer back when the samples went (discovery finishes one side first)
    gets them repaired then, instead of losing all but the first when the process exits."""
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    if qos.reliability == ReliabilityPolicy.RELIABLE:
        pub.wait_for_all_acked(Duration(seconds=ACK_WAIT_S))
