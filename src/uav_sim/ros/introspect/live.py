"""Inspect a running mission like the ros2 CLI: topic list/echo/hz/info, node list, graph.

The ros2 CLI is not installable from PyPI; these commands use rclpy's graph API and print
in the ros2 CLI's shapes, so habits carry over. A mission is found by its domain id: the
`--domain` given, the one its run directory records (`--run runs/x.run`), $ROS_DOMAIN_ID,
or the newest mission under ./runs whose processes are still alive.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_sim.config.scenario import ConfigError

INSPECT_NODE = "_uav_formation_inspect"  # leading underscore: hidden, like the ros2 daemon's node
SETTLE_S = 1.5  # the graph is taken once nothing changed for this long ...
MIN_LISTEN_S = 3.0  # ... and it has been watched for at least this long (or shows the run's plan) ...
DISCOVERY_LIMIT_S = 8.0  # ... or after this long
PLANNED_SETTLE_S = 1.0  # quiet period once every planned node is seen (its endpoints trail it)
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name of an endpoint whose node is not known yet


@dataclass(frozen=True)
class Target:
    """Where the mission runs: its domain, discovery range and (when known) run directory."""

    domain: int
    discovery: str = "localhost"
    run_dir: Path | None = None
    discovery_server: str | None = None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_run(run_dir: Path) -> dict[str, Any]:
    path = run_dir / "run.json"
    try:
        info = json.loads(path.read_text())
    except (FileNotFoundError, NotADirectoryError):
        raise ConfigError(str(run_dir), "", "no run.json here: not a run directory written by `uav-formation run`") \
            from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), "", f"unreadable run.json ({getattr(exc, 'msg', exc)})") from None
    domain = info.get("domain") if isinstance(info, dict) else None
    if not isinstance(domain, int) or isinstance(domain, bool) or not 0 <= domain <= 232:
        raise ConfigError(str(path), "", f"no ROS_DOMAIN_ID in 0..232 under 'domain' (got {domain!r})")
    return info


def live_runs(root: Path = Path("runs")) -> list[tuple[float, Path, dict[str, Any]]]:
    """Run directories under root whose worker processes are still alive, newest first."""
    found = []
    for info_path in root.rglob("run.json") if root.is_dir() else []:
        try:
            info = json.loads(info_path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        pids = list((info.get("pids") or {}).values())
        if pids and any(_alive(int(p)) for p in pids):
            found.append((info_path.stat().st_mtime, info_path.parent, info))
    return sorted(found, key=lambda x: x[0], reverse=True)


def resolve_target(domain: int | None, run: str | None, discovery: str | None,
                   discovery_server: str | None = None) -> Target:
    """--domain, else --run's run.json, else $ROS_DOMAIN_ID, else the newest live run."""
    from dataclasses import replace

    t = _resolve(domain, run, discovery)
    if discovery_server is None and t.run_dir is not None and (t.run_dir / "run.json").exists():
        with_server = json.loads((t.run_dir / "run.json").read_text()).get("discovery_server")
        discovery_server = with_server
    return replace(t, discovery_server=discovery_server)


def _resolve(domain: int | None, run: str | None, discovery: str | None) -> Target:
    if domain is not None:
        if not 0 <= domain <= 232:
            raise ConfigError("--domain", "", f"ROS_DOMAIN_ID must be in 0..232, got {domain}")
        run_dir = Path(run) if run else _run_of_domain(domain)
        return Target(domain, discovery or "localhost", run_dir)
    if run:
        info = _read_run(Path(run))
        return Target(int(info["domain"]), discovery or info.get("discovery", "localhost"), Path(run))
    env = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if env:
        if not env.isdigit() or not 0 <= int(env) <= 232:
            raise ConfigError("ROS_DOMAIN_ID", "", f"must be an integer in 0..232, got {env!r}")
        return Target(int(env), discovery or "localhost", _run_of_domain(int(env)))
    runs = live_runs()
    if not runs:
        raise ConfigError("inspect", "", "no running mission found under ./runs; pass --domain N or --run DIR")
    _, run_dir, info = runs[0]
    return Target(int(info["domain"]), discovery or info.get("discovery", "localhost"), run_dir)


def _run_of_domain(domain: int) -> Path | None:
    for _, run_dir, info in live_runs():
        if int(info.get("domain", -1)) == domain:
            return run_dir
    return None


# --- the inspecting node ----------------------------------------------------------------------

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


def _topic_type(insp: Inspector, topic: str, wait: float) -> str:
    node = insp.node
    deadline = time.monotonic() + wait
    while True:
        types = dict(node.get_topic_names_and_types())
        if topic in types and node.get_publishers_info_by_topic(topic):
            return types[topic][0]
        if time.monotonic() > deadline:
            raise ConfigError(topic, "", "no publisher of this topic on the domain (is the mission running?)")
        insp.spin(0.1)


# --- output shapes ----------------------------------------------------------------------------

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
    type_name = _topic_type(insp, topic, wait)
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
            f"Topic type: {info.topic_type}", f"Endpoint type: {info.endpoint_type.name}",
            f"GID: {gid}", *qos_lines(info.qos_profile)]


def _subscription_qos(node: Any, topic: str) -> Any:
    """A QoS that matches every publisher of the topic (reliable only if they all are)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    pubs = node.get_publishers_info_by_topic(topic)
    reliable = bool(pubs) and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
    return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def subscribe(insp: Inspector, topic: str, callback: Callable[[Any], None], wait: float) -> Any:
    from uav_sim.ros.transport.message_types import message_class

    node = insp.node
    type_name = _topic_type(insp, topic, wait)
    try:
        cls = message_class(type_name)
    except (ImportError, AttributeError, ValueError):
        raise ConfigError(topic, "", f"message type {type_name} is not installed here") from None
    return node.create_subscription(cls, topic, callback, _subscription_qos(node, topic))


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


# --- the live consensus graph -------------------------------------------------------------------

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
