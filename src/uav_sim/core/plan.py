"""The mission's node graph on paper: which node publishes and subscribes to which topic.

Derived from the scenario alone (never hard-coded), pure Python. The nodes use it to
create their endpoints and to know how many subscribers each publisher must match
before the mission may start; the inspection tools compare it with the live graph.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Collection
from dataclasses import dataclass

from uav_msgs_py.topics import (
    CLOCK,
    CLOCK_NODE,
    DIAGNOSTICS,
    LEADER_CORRECTION,
    LEADER_DESIRED,
    LEADER_NODE,
    LEADER_REFERENCE,
    MARKERS,
    RECORDER_NODE,
    UAV_KINDS,
    VIEW_NODE,
    all_topics,
    uav_name,
    uav_topic,
)
from uav_sim.config.scenario import Scenario
from uav_sim.core.wiring import uav_wiring

MODES = ("lockstep", "realtime")
ROLES = ("uav", "leader", "clock", "recorder", "view")


@dataclass(frozen=True)
class NodePlan:
    name: str
    role: str
    uav: int | None  # 0-based UAV index for role "uav"
    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]


def uav_subscriptions(s: Scenario, i: int, lockstep: bool) -> tuple[str, ...]:
    """Topics UAV i reads: its neighbours' estimates, the leader UAV (leader_follower), the
    states its safety filter reads (UAVs it only hears for safety get no other topic), the VL."""
    w = uav_wiring(s, i)
    graph_nb = set(int(j) for j in s.graph.adjacency[i].nonzero()[0])
    safety = {w.world[r] for r in w.safety}
    lead = w.world[w.leader_follower.leader_row] if w.leader_follower is not None else None
    topics = []
    for j in w.uav_inputs:
        if j in graph_nb or j == lead:
            topics.append(uav_topic(j, "consensus"))
        if j in graph_nb:
            topics.append(uav_topic(j, "maxdist"))
        if j == lead or j in safety:
            topics.append(uav_topic(j, "state"))
    if w.hears_leader:
        topics.append(LEADER_REFERENCE)
    if lockstep:
        topics.append(CLOCK)
    return tuple(topics)


def mission_plan(s: Scenario, mode: str) -> list[NodePlan]:
    lockstep = mode == "lockstep"
    plan = [NodePlan(uav_name(i), "uav", i, (*(uav_topic(i, k) for k in UAV_KINDS), DIAGNOSTICS),
                     uav_subscriptions(s, i, lockstep)) for i in range(s.n)]
    linked = [int(i) for i in s.graph.leader_links.nonzero()[0]]
    leader_out = (LEADER_DESIRED, LEADER_CORRECTION, LEADER_REFERENCE, DIAGNOSTICS)
    plan.append(NodePlan(LEADER_NODE, "leader", None, leader_out,
                         tuple(uav_topic(j, "maxdist") for j in linked) + ((CLOCK,) if lockstep else ())))
    if lockstep:
        plan.append(NodePlan(CLOCK_NODE, "clock", None, (CLOCK,),
                             tuple(uav_topic(i, "state") for i in range(s.n)) + (LEADER_REFERENCE,)))
    # the view reads the recorder's stream in its process: no subscriptions of its own
    plan.append(NodePlan(VIEW_NODE, "view", None, (MARKERS,), ()))
    plan.append(NodePlan(RECORDER_NODE, "recorder", None, (), tuple(all_topics(s.n, lockstep))))
    return plan


def expected_subscribers(plan: list[NodePlan], standbys: Collection[str] = ()) -> Counter:
    """topic -> number of subscriptions on it in the whole mission. A respawn's warm standby of each
    UAV in `standbys` subscribes to what its UAV does, and to the UAV's state (what it resumes from)."""
    out = Counter(t for node in plan for t in node.subscribes)
    for node in plan:
        if node.name in standbys and node.uav is not None:
            out.update((*node.subscribes, uav_topic(node.uav, "state")))
    return out


def topic_types(s: Scenario, mode: str) -> dict[str, str]:
    return all_topics(s.n, mode == "lockstep")



PART_ROLES = ("uav", "leader", "clock", "recorder")  # `--role`; the formation view goes with the recorder


def select_part(s: Scenario, mode: str, only: list[str], roles: list[str]) -> set[str] | None:
    """Node names of a partial run (`--only uav_1,uav_2`, `--role leader`), or None for all.

    Raises ConfigError naming the valid choices for an unknown node or role.
    """
    from uav_sim.config.scenario import ConfigError

    if not only and not roles:
        return None
    plan = mission_plan(s, mode)
    names = [p.name for p in plan]
    chosen: set[str] = set()
    for name in only:
        if name not in names:
            raise ConfigError("--only", "", f"no node {name!r} in this mission (nodes: {', '.join(names)})")
        chosen.add(name)
    for role in roles:
        if role not in PART_ROLES:
            raise ConfigError("--role", "", f"unknown role {role!r} (expected one of {', '.join(PART_ROLES)})")
        if role == "clock" and mode != "lockstep":
            raise ConfigError("--role", "", "role clock exists only in lockstep mode")
        chosen |= {p.name for p in plan if p.role == role or (role == "recorder" and p.role == "view")}
    if RECORDER_NODE in chosen:
        chosen.add(VIEW_NODE)
    elif VIEW_NODE in chosen:
        raise ConfigError("--only", "", f"{VIEW_NODE} reads the recorder's messages: run it with {RECORDER_NODE}")
    return chosen
