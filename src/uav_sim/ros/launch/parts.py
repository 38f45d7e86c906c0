"""Partial runs: the parts of one mission started on several hosts meet over DDS itself.

Each part (`uav-formation run --only ... / --role ...`) announces on the hidden topic
/_mission/parts (std_msgs/String holding JSON; reliable, transient-local, so a part that
joins late still reads every earlier announcement) when its workers are ready, and the
part holding the recorder announces when the bag holds every message. A part starts its
workers once the ready parts cover the whole mission plan, at the same wall time for all:
the latest ready time plus START_MARGIN_S (realtime needs the hosts' clocks in sync, NTP).
"""

from __future__ import annotations

import json
import os
import socket
import time
from typing import Any

START_MARGIN_S = 1.0


class PartCoordinator:
    """A hidden rclpy node of the orchestrator process that talks to the other parts."""

    def __init__(self, domain: int, env: dict[str, str], nodes: set[str], planned: set[str],
                 namespace: str | None = None):
        for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DISCOVERY_SERVER", "FASTDDS_BUILTIN_TRANSPORTS",
                    "RMW_IMPLEMENTATION", "ROS_SUPER_CLIENT"):
            if key in env:
                os.environ[key] = env[key]
            else:
                os.environ.pop(key, None)
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from uav_msgs_py.topics import PARTS, ros_name
        from uav_sim.ros.transport.qos_profiles import profile_for

        self._String = String
        self.part_id = f"{socket.gethostname()}-{os.getpid()}"
        self.nodes, self.planned = set(nodes), set(planned)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(f"_mission_part_{os.getpid()}", context=self.context, namespace=namespace or "",
                                      start_parameter_services=False, enable_rosout=False)
        self.pub = self.node.create_publisher(String, ros_name(PARTS), profile_for(PARTS))
        self.node.create_subscription(String, ros_name(PARTS), self._on_message, profile_for(PARTS))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.seen: dict[str, dict[str, dict[str, Any]]] = {}  # part id -> state -> announcement

    def _on_message(self, msg: Any) -> None:
        try:
            doc = json.loads(msg.data)
            self.seen.setdefault(str(doc["part"]), {})[str(doc["state"])] = doc
        except (ValueError, KeyError, TypeError):
            return  # not one of ours: ignored

    def announce(self, state: str, **fields: Any) -> None:
        doc = {"part": self.part_id, "state": state, "nodes": sorted(self.nodes), "t": time.time(), **fields}
        self.pub.publish(self._String(data=json.dumps(doc)))

    def poll(self, seconds: float = 0.05) -> None:
        self.executor.spin_once(timeout_sec=seconds)

    def ready_nodes(self) -> set[str]:
        return {n for states in self.seen.values() if "ready" in states for n in states["ready"]["nodes"]}

    def duplicates(self) -> dict[str, list[str]]:
        """Nodes this part runs that another part runs too -> the other parts' ids."""
        out: dict[str, list[str]] = {}
        for part, states in self.seen.items():
            if part != self.part_id and "ready" in states:
                for n in set(states["ready"]["nodes"]) & self.nodes:
                    out.setdefault(n, []).append(part)
        return out

    def all_ready(self) -> bool:
        return self.planned <= self.ready_nodes()

    def start_at(self) -> float:
        return max(states["ready"]["t"] for states in self.seen.values() if "ready" in states) + START_MARGIN_S

    def recorded(self) -> bool:
        return any("recorded" in states for states in self.seen.values())

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=0.5)
        self.node.destroy_node()
        self.context.try_shutdown()
