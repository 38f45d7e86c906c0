"""Inspect a running mission like the ros2 CLI: topic list/echo/hz/bw/info, node list/info, graph.

The ros2 CLI is not installable from PyPI; these commands use rclpy's graph API and print
in the ros2 CLI's shapes, so habits carry over. A mission is found by its domain id: the
`--domain` given, the one its run directory records (`--run runs/x.run`), $ROS_DOMAIN_ID,
or the newest mission under ./runs whose processes are still alive.

The parts live in this package: target (which mission), inspector (the hidden node),
topic (info, echo, hz, bw), node_info and graph_diff (the consensus graph against the scenario). This
module gathers their public names, the ones the CLI calls.
"""

from __future__ import annotations

from uav_sim.ros.introspect.graph_diff import GraphDiff, compare_links, expected_links, format_graph, live_links
from uav_sim.ros.introspect.inspector import (
    DISCOVERY_LIMIT_S,
    INSPECT_NODE,
    MIN_LISTEN_S,
    PLANNED_SETTLE_S,
    SETTLE_S,
    UNKNOWN_NODE,
    Inspector,
    hidden,
    inspector,
    nodes,
    planned_nodes,
    topic_type,
    topics,
)
from uav_sim.ros.introspect.node_info import node_info
from uav_sim.ros.introspect.target import Target, live_runs, resolve_target
from uav_sim.ros.introspect.topic import (
    RateWindow,
    SizeWindow,
    bw,
    echo,
    field_of,
    format_bw,
    format_rate,
    hz,
    message_to_data,
    qos_lines,
    subscribe,
    to_yaml,
    topic_info,
)

__all__ = [
    "DISCOVERY_LIMIT_S", "INSPECT_NODE", "MIN_LISTEN_S", "PLANNED_SETTLE_S", "SETTLE_S", "UNKNOWN_NODE",
    "GraphDiff", "Inspector", "RateWindow", "SizeWindow", "Target", "bw", "compare_links", "echo", "expected_links",
    "field_of", "format_bw", "format_graph", "format_rate", "hidden", "hz", "inspector", "live_links", "live_runs",
    "message_to_data", "node_info", "nodes", "planned_nodes", "qos_lines", "resolve_target", "subscribe", "to_yaml",
    "topic_info", "topic_type", "topics",
]
