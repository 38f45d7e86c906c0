"""The live consensus graph against the scenario's: who hears whom, what is missing, what is unexpected."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uav_sim.ros.introspect.inspector import Inspector


def _source(topic: str) -> str | None:
    """The agent whose estimate a UAV reads on this topic ('uav_3', 'leader'), if any."""
    from uav_msgs_py.topics import LEADER_REFERENCE

    if topic == LEADER_REFERENCE:
        return "leader"
    parts = topic.strip("/").split("/")
    if len(parts) == 2 and parts[0].startswith("uav_") and parts[1] in ("consensus", "maxdist", "state"):
        return parts[0]
    return None


def expected_links(s: Any, mode: str) -> dict[str, set[str]]:
    """uav_i -> the agents it must hear, from the scenario (what the nodes subscribe to)."""
    from uav_msgs_py.topics import uav_name
    from uav_sim.core.plan import uav_subscriptions

    return {uav_name(i): {src for t in uav_subscriptions(s, i, mode == "lockstep") if (src := _source(t))}
            for i in range(s.n)}


def live_links(insp: Inspector) -> dict[str, set[str]]:
    """uav_i -> the agents it hears now: topics it subscribes to that the source publishes."""
    from uav_msgs_py.topics import LEADER_NODE

    node = insp.node

    def snapshot() -> tuple:
        links = {}
        for name, ns in node.get_node_names_and_namespaces():
            if not name.startswith("uav_"):
                continue
            heard = set()
            for topic, _ in node.get_subscriber_names_and_types_by_node(name, ns):
                src = _source(topic)
                if src is None:
                    continue
                publishers = {i.node_name for i in node.get_publishers_info_by_topic(topic)}
                if (LEADER_NODE if src == "leader" else src) in publishers:
                    heard.add(src)
            links[name] = tuple(sorted(heard))
        return tuple(sorted(links.items()))

    return {k: set(v) for k, v in insp.settle(snapshot)}


@dataclass
class GraphDiff:
    rows: list[tuple[str, list[str], list[str], list[str]]]  # uav, heard, missing, unexpected
    absent: list[str]  # UAV nodes of the scenario not on the graph
    extra: list[str]  # UAV nodes on the graph the scenario does not have

    @property
    def ok(self) -> bool:
        return not self.absent and not self.extra and all(not m and not u for _, _, m, u in self.rows)


def _uav_key(name: str) -> tuple[int, str]:
    tail = name.rsplit("_", 1)[-1]
    return (int(tail), name) if tail.isdigit() else (10**9, name)


def compare_links(expected: dict[str, set[str]], live: dict[str, set[str]]) -> GraphDiff:
    rows = []
    for uav in sorted(expected, key=_uav_key):
        heard = live.get(uav, set())
        rows.append((uav, sorted(heard, key=_uav_key), sorted(expected[uav] - heard, key=_uav_key),
                     sorted(heard - expected[uav], key=_uav_key)))
    return GraphDiff(rows, sorted(set(expected) - set(live), key=_uav_key),
                     sorted(set(live) - set(expected), key=_uav_key))


def format_graph(diff: GraphDiff, domain: int) -> list[str]:
    n_exp = sum(len(h) - len(u) + len(m) for _, h, m, u in diff.rows)
    n_live = sum(len(h) for _, h, _, _ in diff.rows)
    out = [f"consensus graph on domain {domain} (who hears whom: receiver <- senders)"]
    width = max((len(r[0]) for r in diff.rows), default=5)
    for uav, heard, missing, unexpected in diff.rows:
        notes = [f"MISSING {', '.join(missing)}"] if missing else []
        notes += [f"UNEXPECTED {', '.join(unexpected)}"] if unexpected else []
        status = "; ".join(notes) if notes else "ok"
        if uav in diff.absent:
            status = "NODE NOT RUNNING"
        out.append(f"  {uav:<{width}} <- {', '.join(heard) or '(nobody)':<40} {status}")
    for uav in diff.extra:
        out.append(f"  {uav:<{width}}    node on the graph but not in the scenario: UNEXPECTED")
    missing = sum(len(m) for _, _, m, _ in diff.rows)
    unexpected = sum(len(u) for _, _, _, u in diff.rows)
    out.append(f"links: {n_exp} in the scenario, {n_live} live, {missing} missing, {unexpected} unexpected"
               + ("" if diff.ok else "  <- differs from the scenario"))
    return out
