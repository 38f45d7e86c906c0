"""How many matches each endpoint of a process has made so far: the DDS matched status's
total_count, read on demand (no wait set, no callback, nothing on the hot path).

Why not get_subscription_count(): a reader of a SIGKILLed process stays matched until its
participant's lease runs out (about 20 s with Fast DDS, measured), so a count cannot tell a
respawned node's new subscription from the dead one's; the total only grows, one per match
(launch.rejoin.MatchBook compares it with the total when the worker was ready).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from rclpy.event_handler import QoSPublisherEventType, QoSSubscriptionEventType, UnsupportedEventTypeError
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

Key = tuple[str, str, int]  # ("pub" | "sub", topic, index among this process's endpoints of the topic)


class EndpointMatches:
    """The total match counts of every publisher and subscription of some nodes."""

    def __init__(self, nodes: list[Node]):
        self._handles: dict[Key, Any] = {}
        self._last: dict[Key, int] = {}
        kinds = (("pub", "publishers", QoSPublisherEventType.RCL_PUBLISHER_MATCHED),
                 ("sub", "subscriptions", QoSSubscriptionEventType.RCL_SUBSCRIPTION_MATCHED))
        seen: Counter = Counter()
        for node in nodes:
            for kind, attr, event in kinds:
                for endpoint in getattr(node, attr):
                    topic = endpoint.topic_name
                    key = (kind, topic, seen[(kind, topic)])
                    seen[(kind, topic)] += 1
                    try:
                        with endpoint.handle:
                            self._handles[key] = _rclpy.EventHandle(endpoint.handle, event)
                    except UnsupportedEventTypeError:  # an RMW without the matched event: no evidence
                        continue

    def totals(self) -> dict[Key, int]:
        """Each endpoint's number of matches since it was made (the last value if none is to be had)."""
        for key, handle in self._handles.items():
            with handle:
                status = handle.take_event()
            if status is not None:
                self._last[key] = int(status.total_count)
        return dict(self._last)

    def close(self) -> None:
        """Release the handles (before their nodes are destroyed)."""
        for handle in self._handles.values():
            handle.destroy_when_not_in_use()
        self._handles.clear()
