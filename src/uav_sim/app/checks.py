"""Every option of a mission checked, and its scenario loaded, before anything is touched.

A refused mission must not have removed the bag it was asked to overwrite, nor started a
process: `check` raises ConfigError (one line naming the CLI flag, exit code 2 in the CLI)
and otherwise returns the MissionPlan that `run` and `start` fly.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from uav_sim.config.options import Layout, MissionOptions, Mode, Role
from uav_sim.config.scenario import ConfigError

if TYPE_CHECKING:
    from uav_sim.config.scenario import Scenario
    from uav_sim.core.faults import Fault

# options that act on the ROS 2 graph (field -> flag): an error in process, not ignored
GRAPH_ONLY = {"faults": "--fault", "respawn": "--respawn", "delay_ms": "--delay", "loss_pct": "--loss",
              "rt_priority": "--rt-priority", "only": "--only", "roles": "--role", "namespace": "--namespace"}


@dataclass
class MissionPlan:
    """A checked mission: its options (the node layout resolved) and what they made."""

    options: MissionOptions
    scenario: Scenario
    tuned_used: Path | None = None  # the tuned-parameter file variant proposed read
    part: set[str] | None = None  # a partial run: this host's node names
    faults: list[Fault] = field(default_factory=list)


def check(options: MissionOptions) -> MissionPlan:
    """Check a mission of any mode (ConfigError) and load its scenario."""
    from uav_sim.config.variants import load_variant

    refuse_graph_options_inproc(options)
    if options.mode.graph:
        return check_graph(options)
    scenario, tuned_used = load_variant(options.config, options.variant, list(options.overrides), options.tuned)
    return MissionPlan(options, scenario, tuned_used)


def refuse_graph_options_inproc(options: MissionOptions) -> None:
    """Options that act on the ROS 2 graph are an error in mode inproc, not ignored; so is
    --bag (the in-process engine records no bag)."""
    if options.mode is not Mode.INPROC:
        return
    if options.bag is not None:
        raise ConfigError("--bag", "", "--mode inproc records no bag: give --mode lockstep or realtime, or no --bag")
    given = [flag for name, flag in GRAPH_ONLY.items() if getattr(options, name)]  # unset: None, False, 0, ()
    if given:
        raise ConfigError(given[0], "", "acts on the ROS 2 node graph: give --mode lockstep or realtime")


def check_graph(options: MissionOptions) -> MissionPlan:
    """Check a lockstep or realtime mission; the plan holds the resolved node layout."""
    from uav_sim.config.variants import load_variant
    from uav_sim.ros.launch.layout import check_cpu
    from uav_sim.ros.launch.orchestrator import check_capacity, node_groups

    o = options
    if o.bag is None:
        raise ConfigError("--bag", "", f"--mode {o.mode} records a bag: give --bag DIR")
    if o.domain is not None and not 0 <= o.domain <= 232:
        raise ConfigError("--domain", "", f"ROS_DOMAIN_ID must be in 0..232, got {o.domain}")
    per = str(o.nodes_per_process)
    if per == Layout.AUTO:
        per = "1" if needs_process_per_node(o) else Layout.ALL.value
    if per != Layout.ALL and not (per.isdigit() and int(per) >= 1):
        raise ConfigError("--nodes-per-process", "", f"must be a whole number >= 1 or all, got {per}")
    o = o.replace(nodes_per_process=Layout.ALL if per == Layout.ALL else int(per))
    if not (o.bag_split_s > 0 and math.isfinite(o.bag_split_s)):
        raise ConfigError("--bag-split", "", f"must be a positive number of seconds, got {o.bag_split_s}")
    scenario, tuned_used = load_variant(o.config, o.variant, list(o.overrides), o.tuned)
    part = check_part(o, scenario)
    faults = check_faults(o, scenario)
    check_loss(o, part)
    check_rt_priority(o)
    o = check_namespace(o)
    groups = node_groups(scenario, o.mode, o.nodes_per_process, part)
    check_capacity(len(groups))
    uavs = sum(name.startswith("uav_") for g in groups for name in g)
    check_cpu(uavs, o.nodes_per_process, len(groups), mode=o.mode, dt=scenario.dt, duration=scenario.duration,
              force=o.force)
    return MissionPlan(o, scenario, tuned_used, part, faults)


def needs_process_per_node(o: MissionOptions) -> bool:
    """Faults act on whole processes, loss on the links between them, and a multi-host
    run places nodes by host: those need one process per node. Anything else runs fastest
    with every node in one process (docs: at every N measured)."""
    return bool(o.faults or o.loss_pct is not None or o.only or o.roles)


def check_part(o: MissionOptions, scenario: Scenario) -> set[str] | None:
    """Check only/roles/discovery server; the node names of this host's part, or None."""
    from uav_sim.core.plan import select_part

    only = [n for x in o.only for n in x.split(",") if n]
    roles = [r for x in o.roles for r in x.split(",") if r]
    part = select_part(scenario, o.mode, only, roles)
    server = o.discovery_server
    if server is not None and not re.fullmatch(r"[A-Za-z0-9.\-]+:\d{1,5}", server):
        raise ConfigError("--discovery-server", "", f"expected HOST:PORT, got {server!r}")
    if o.start_discovery_server and server is None:
        raise ConfigError("--start-discovery-server", "", "give the address with --discovery-server HOST:PORT")
    if part is not None and o.domain is None:
        raise ConfigError("--domain", "", "a partial run (--only/--role) needs --domain N, the same on every host")
    return part


def check_faults(o: MissionOptions, scenario: Scenario) -> list[Fault]:
    """Fault specs -> Faults, with the node timeout, the delay and a respawn checked."""
    from uav_sim.core.faults import parse_fault
    from uav_sim.core.plan import mission_plan

    if not math.isfinite(o.node_timeout_s) or o.node_timeout_s <= 0:
        raise ConfigError("--node-timeout", "", f"must be a positive number of seconds, got {o.node_timeout_s}")
    if not math.isfinite(o.delay_ms) or not 0 <= o.delay_ms <= 10_000:
        raise ConfigError("--delay", "", f"must be 0..10000 ms, got {o.delay_ms}")
    names = [p.name for p in mission_plan(scenario, o.mode) if p.role in (Role.UAV, Role.LEADER)]
    faults = [parse_fault(spec, names, scenario.dt, scenario.steps) for spec in o.faults]
    if faults and o.nodes_per_process != 1:
        raise ConfigError("--fault", "", "faults act on whole processes: use --nodes-per-process 1")
    if len({(f.kind, f.node) for f in faults}) < len(faults):
        raise ConfigError("--fault", "", "one fault of each kind per node")
    if o.respawn:
        check_respawn(o, scenario, faults)
    return faults


def check_respawn(o: MissionOptions, scenario: Scenario, faults: list[Fault]) -> None:
    """A respawn needs a killed UAV, the recorder here, and a rejoin step inside the mission."""
    kills = [f for f in faults if f.kind == "kill"]
    if not kills:
        raise ConfigError("--respawn", "", "nothing to respawn: add a kill fault, e.g. --fault kill:uav_4@6.0")
    if any(not f.node.startswith("uav_") for f in kills):
        raise ConfigError("--respawn", "", "only UAV nodes rejoin from their neighbours; the virtual leader "
                          "has no neighbours to take its state from")
    if o.only or o.roles:
        raise ConfigError("--respawn", "", "a respawn needs the whole mission on this host (no --only/--role)")
    after = o.respawn_after_s
    if o.mode == Mode.REALTIME and not (math.isfinite(after) and after >= 0):
        raise ConfigError("--respawn-after", "", f"must be a number >= 0, got {after}")
    if o.mode != Mode.REALTIME and not (math.isfinite(after) and after >= 2 * scenario.dt):
        # lockstep: the clock holds the mission at the rejoin step, after the kill step it gave up on
        raise ConfigError("--respawn-after", "", f"must be at least 2 steps ({2 * scenario.dt:g} s) in lockstep, "
                          f"got {after}")
    for f in kills:
        if f.step + round(after / scenario.dt) > scenario.steps:
            raise ConfigError("--respawn-after", "", f"{f.node} would rejoin after the end of the mission")


def check_loss(o: MissionOptions, part: set[str] | None) -> None:
    """Loss: 0..100 %, the whole mission on this host, a process per node, and a machine that can."""
    loss = o.loss_pct
    if loss is None:
        return
    if not 0 <= loss <= 100:
        raise ConfigError("--loss", "", f"a percentage 0..100, got {loss}")
    if part is not None or o.discovery_server:
        raise ConfigError("--loss", "", "lossy links are built on this host: no --only/--role/--discovery-server")
    if o.nodes_per_process == Layout.ALL:
        raise ConfigError("--loss", "", "loss acts on the links between processes: not with --nodes-per-process all")
    from uav_sim.ros.transport.netns import check_support

    check_support()


def check_namespace(o: MissionOptions) -> MissionOptions:
    """A ROS namespace (names of letters, digits and '_', each starting with a letter), made
    absolute: /fleet_a. None and "/" are the root."""
    import re

    from uav_msgs_py.topics import NAMESPACE_PATTERN

    ns = o.namespace
    if ns is None or ns == "/":
        return o.replace(namespace=None)
    if len(ns) > 200 or not re.fullmatch(NAMESPACE_PATTERN, ns):
        raise ConfigError("--namespace", "", f"not a ROS namespace (letters, digits, _ and /): {ns[:60]!r}")
    return o.replace(namespace="/" + ns.strip("/"))


def check_rt_priority(o: MissionOptions) -> None:
    """SCHED_FIFO priority: in the system's range, and a process allowed to use it."""
    prio = o.rt_priority
    if prio is None:
        return
    if not hasattr(os, "SCHED_FIFO"):
        raise ConfigError("--rt-priority", "", "SCHED_FIFO is not available on this system")
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not low <= prio <= high:
        raise ConfigError("--rt-priority", "", f"must be {low}..{high}, got {prio}")
    if not sched_fifo_allowed(prio):
        raise ConfigError("--rt-priority", "", "SCHED_FIFO needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO "
                          f"of at least {prio}")


def sched_fifo_allowed(prio: int) -> bool:
    """Whether this process (and so the workers it starts) may run under SCHED_FIFO at
    `prio`: tried here, then changed back."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except PermissionError:
        return False
    os.sched_setscheduler(0, policy, param)
    return True
