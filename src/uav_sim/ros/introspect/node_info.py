"""`node info NODE` on a live mission, in the shape of `ros2 node info`: the node's subscribers,
publishers, service servers and clients, action servers and clients, each `name: type`."""

from __future__ import annotations

import time

from uav_sim.config.scenario import ConfigError
from uav_sim.ros.introspect.inspector import Inspector, hidden


def split_name(full: str) -> tuple[str, str]:
    """'/ns/uav_1' -> ('uav_1', '/ns'); 'uav_1' -> ('uav_1', '/')."""
    ns, _, base = ("/" + full.lstrip("/")).rpartition("/")
    return base, ns or "/"


def node_info(insp: Inspector, name: str, include_hidden: bool = False, wait: float = 6.0) -> list[str]:
    """The lines `ros2 node info` prints for node `name` (ConfigError if it is not seen within `wait` s)."""
    from rclpy.action import get_action_client_names_and_types_by_node, get_action_server_names_and_types_by_node

    node, (base, ns) = insp.node, split_name(name)
    deadline = time.monotonic() + wait
    while (base, ns) not in node.get_node_names_and_namespaces():
        if time.monotonic() > deadline:
            raise ConfigError(name, "", "no such node on the domain (is the mission running? see `node list`)")
        insp.spin(0.1)
    full = ns.rstrip("/") + "/" + base
    sections = {  # the endpoints trail the node's name in discovery: the lists settle first
        "Subscribers": lambda: node.get_subscriber_names_and_types_by_node(base, ns),
        "Publishers": lambda: node.get_publisher_names_and_types_by_node(base, ns),
        "Service Servers": lambda: node.get_service_names_and_types_by_node(base, ns),
        "Service Clients": lambda: node.get_client_names_and_types_by_node(base, ns),
        "Action Servers": lambda: get_action_server_names_and_types_by_node(node, base, ns),
        "Action Clients": lambda: get_action_client_names_and_types_by_node(node, base, ns),
    }
    found = insp.settle(lambda: tuple(tuple(sorted((n, tuple(t)) for n, t in get())) for get in sections.values()),
                        complete=lambda got: bool(got[0] or got[1]))
    twins = sum(1 for n, s in node.get_node_names_and_namespaces() if (n, s) == (base, ns))
    out = [f"There are {twins} nodes in the graph with the exact name \"{full}\". You are seeing information "
           "about only one of them."] if twins > 1 else []
    out.append(full)
    for title, entries in zip(sections, found, strict=True):
        out.append(f"  {title}:")
        shown = [f"    {n}: {', '.join(t)}" for n, t in entries if include_hidden or not hidden(n)]
        out += shown or [""]  # ros2 prints an empty line for an empty section
    return out
