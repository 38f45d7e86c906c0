"""The inspecting node: a hidden rclpy node on the mission's domain that waits for discovery to settle.

rclpy is imported only when an inspector starts, so importing this module needs no ROS install.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from uav_sim.config.scenario import ConfigError
from uav_sim.ros.introspect.target import Target

INSPECT_NODE = "_uav_formation_inspect"  # leading underscore: hidden, like the ros2 daemon's node
SETTLE_S = 1.5  # the graph is taken once nothing changed for this long ...
MIN_LISTEN_S = 3.0  # ... and it has been watched for at least this long (or shows the run's plan) ...
DISCOVERY_LIMIT_S = 8.0  # ... or after this long
PLANNED_SETTLE_S = 1.0  # quiet period once every planned node is seen (its endpoints trail it)
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name of an endpoint whose node is not known yet


class Inspector:
    """A hidden rclpy node on the mission's domain, with its own context and executor.

    planned_nodes: the node names the run directory's plan has (when known); discovery
    is complete as soon as all of them are seen, instead of after a quiet period.
    """

    def __init__(self, node: Any, executor: Any, planned_nodes: set[str] | None = None):
        self.node, self.executor, self.planned_nodes = node, executor, planned_nodes

    def complete(self, value: Any) -> bool:
        if not value or not self.endpoint_nodes_known():
            return False
        if self.planned_nodes:
            seen = {n for n, _ in self.node.get_node_names_and_namespaces()}
            return self.planned_nodes <= seen
        return True

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(0.05, left))

    def settle(self, what: Callable[[], Any], limit: float = DISCOVERY_LIMIT_S,
               complete: Callable[[Any], bool] | None = None) -> Any:
        """what() once it is complete and has not changed for SETTLE_S (discovery is gradual)."""
        complete = complete or self.complete
        t0 = time.monotonic()
        last, since = what(), time.monotonic()
        while time.monotonic() - t0 < limit:
            self.spin(0.1)
            now = what()
            if now != last:
                last, since = now, time.monotonic()
            elif complete(last):
                quiet, watched = time.monotonic() - since, time.monotonic() - t0
                planned_done = bool(self.planned_nodes) and quiet >= PLANNED_SETTLE_S
                if planned_done or (quiet >= SETTLE_S and watched >= MIN_LISTEN_S):
                    break
        return last

    def endpoint_nodes_known(self) -> bool:
        """Every endpoint on the graph has its node's name (node names arrive after endpoints)."""
        node = self.node
        for topic, _ in node.get_topic_names_and_types():
            for info in (*node.get_publishers_info_by_topic(topic), *node.get_subscriptions_info_by_topic(topic)):
                if info.node_name == UNKNOWN_NODE:
                    return False
        return True


@contextmanager
def inspector(target: Target, planned: set[str] | None = None) -> Iterator[Inspector]:
    """An Inspector on the target's domain and discovery range; torn down on exit.

    planned: node names to wait for (default: the run directory's plan, when known).
    """
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST" if target.discovery == "localhost" else "SUBNET"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if target.discovery_server:  # a super client sees the whole graph, not just what it matches
        os.environ["ROS_DISCOVERY_SERVER"] = target.discovery_server
        os.environ["ROS_SUPER_CLIENT"] = "TRUE"
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=target.domain)
    node = rclpy.create_node(INSPECT_NODE, context=context, start_parameter_services=False,
                             enable_rosout=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield Inspector(node, executor, planned if planned is not None else planned_nodes(target))
    finally:
        executor.shutdown(timeout_sec=0.5)
        node.destroy_node()
        context.try_shutdown()


def planned_nodes(target: Target) -> set[str] | None:
    """Node names of the run directory's mission plan, or None when the run is unknown."""
    if target.run_dir is None:
        return None
    try:
        from uav_sim.config.scenario import load_scenario
        from uav_sim.core.plan import mission_plan

        info = json.loads((target.run_dir / "run.json").read_text())
        s = load_scenario(target.run_dir / "scenario.yaml")
        return {p.name for p in mission_plan(s, info.get("mode", "lockstep"))}
    except (OSError, ValueError, ConfigError):
        return None


def hidden(name: str) -> bool:
    return any(part.startswith("_") for part in name.split("/") if part)


def topics(insp: Inspector, include_hidden: bool = False) -> list[tuple[str, list[str]]]:
    node = insp.node
    found = insp.settle(lambda: sorted((n, tuple(t)) for n, t in node.get_topic_names_and_types()))
    return [(n, list(t)) for n, t in found if include_hidden or not hidden(n)]


def nodes(insp: Inspector, include_hidden: bool = False) -> list[str]:
    node = insp.node
    found = insp.settle(lambda: sorted((ns.rstrip("/") + "/" + n) for n, ns in node.get_node_names_and_namespaces()))
    return [n for n in found if include_hidden or not hidden(n)]


def topic_type(insp: Inspector, topic: str, wait: float) -> str:
    """The type of a topic once a publisher of it is seen (ConfigError after `wait` seconds)."""
    node = insp.node
    deadline = time.monotonic() + wait
    while True:
        types = dict(node.get_topic_names_and_types())
        if topic in types and node.get_publishers_info_by_topic(topic):
            return types[topic][0]
        if time.monotonic() > deadline:
            raise ConfigError(topic, "", "no publisher of this topic on the domain (is the mission running?)")
        insp.spin(0.1)
