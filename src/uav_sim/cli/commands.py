"""`uav-formation` command line: run one variant, compare all variants.

Bad input (configs, overrides, paths) ends with one line on stderr and exit code 2.

Exit codes:
  0    ok
  1    an unhealthy run (uav_sim.core.health: the formation error or the spread of the frame
       estimates passed its bound, a value went non-finite, the governor failed): `run`,
       `compare` and `score` print their output, then one warning line a run on stderr;
       or a failed mission (a node crashed, the graph stalled); `graph`: a link differs
       from the scenario; `topic echo/hz`: too few messages
  2    bad input (configs, overrides, paths, options)
  130  interrupted (Ctrl-C; the bag is closed and readable)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from uav_msgs_py.topics import RECORDER_NODE
from uav_sim.analysis import latency
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.analysis.tables import comparison_markdown, fmt
from uav_sim.config.scenario import ConfigError
from uav_sim.config.variants import VARIANTS
from uav_sim.core.health import Health, merge, record_fields

EXIT_UNHEALTHY = 1
EXIT_BAD_INPUT = 2
EXIT_CODES = __doc__[__doc__.index("Exit codes:"):].rstrip()
MODES = ("inproc", "lockstep", "realtime")


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def run_inproc(config: str, variant: str, overrides: list[str], tuned: str | None) -> dict[str, Any]:
    """Run one variant in-process and return the JSON record (metrics + run facts)."""
    from uav_sim.analysis.metrics import score_trajectory
    from uav_sim.config.variants import load_variant
    from uav_sim.engine.inproc import run

    scenario, tuned_used = load_variant(config, variant, overrides, tuned)
    traj = run(scenario, variant)
    metrics = score_trajectory(traj)
    record: dict[str, Any] = {"variant": variant, "mode": "inproc", "scenario": scenario.name,
                              "n_uavs": scenario.n, "steps": scenario.steps,
                              "wall_s": traj.wall_s,
                              "tuned": str(tuned_used) if tuned_used else None}
    record.update({k: metrics[k] for k in METRIC_KEYS})
    record.update(record_fields(traj.health))
    return record


def node_health(reports: list[dict]) -> dict[str, Health]:
    """What each node said of its own health at the end of a graph run (its report's "health")."""
    return {r["node"]: Health.from_dict(r["health"]) for r in reports if isinstance(r.get("health"), dict)}


def warn_unhealthy(records: list[dict[str, Any]]) -> int:
    """One warning line on stderr for each unhealthy record; EXIT_UNHEALTHY if there was one, else 0."""
    bad = [r for r in records if r.get("healthy") is False]
    for r in bad:
        print(f"uav-formation: warning: unhealthy run ({r.get('variant') or r.get('bag')}): {r.get('health')}",
              file=sys.stderr)
    return EXIT_UNHEALTHY if bad else 0


def checked_graph_run(args: argparse.Namespace, variant: str) -> dict[str, Any]:
    """Check every option of a graph run and load its scenario, before anything is touched:
    a refused run must not have removed the bag it was asked to overwrite (ConfigError)."""
    from uav_sim.config.variants import load_variant
    from uav_sim.ros.launch.orchestrator import check_capacity, node_groups

    if args.domain is not None and not 0 <= args.domain <= 232:
        raise ConfigError("--domain", "", f"ROS_DOMAIN_ID must be in 0..232, got {args.domain}")
    per = str(args.nodes_per_process)  # compare calls this once per variant: parsed after the first
    if per == "auto":
        per = "1" if needs_process_per_node(args) else "all"
    if per != "all" and not (per.isdigit() and int(per) >= 1):
        raise ConfigError("--nodes-per-process", "", f"must be a whole number >= 1 or all, got {per}")
    args.nodes_per_process = per if per == "all" else int(per)
    if not (args.bag_split > 0 and math.isfinite(args.bag_split)):
        raise ConfigError("--bag-split", "", f"must be a positive number of seconds, got {args.bag_split}")
    scenario, tuned_used = load_variant(args.config, variant, args.set, args.tuned)
    part = multi_host_options(args, scenario)
    options = {"scenario": scenario, "tuned_used": tuned_used, "part": part,
               "faults": fault_options(args, scenario), "loss_pct": loss_options(args, part),
               "rt_priority": rt_priority_option(args)}
    check_capacity(len(node_groups(scenario, args.mode, args.nodes_per_process, part)))
    if not getattr(args, "noted", False):  # once a command (compare checks 5 variants), after every check
        args.noted = True
        if options["loss_pct"] is not None:
            loss = options["loss_pct"]
            print(f"uav-formation: note: --loss {loss} drops {loss} % of the UDP packets between UAV and leader "
                  "processes (one network namespace each, nftables); UDP transport and subnet discovery forced",
                  file=sys.stderr)
        if args.delay:
            print(f"uav-formation: note: --delay {args.delay:g} ms is emulated in the nodes' receive path "
                  "(no kernel delay queue on this machine)", file=sys.stderr)
    return options


def run_distributed(args: argparse.Namespace, variant: str, bag: str, o: dict[str, Any]) -> dict[str, Any]:
    """Run one variant as a ROS 2 graph and score its bag (same record as run_inproc);
    o: what checked_graph_run made of its options."""
    from uav_sim.records.bagio import score_bag
    from uav_sim.ros.launch.orchestrator import run_mission

    scenario, tuned_used, part, faults = o["scenario"], o["tuned_used"], o["part"], o["faults"]
    out = run_mission(scenario, args.mode, Path(bag), nodes_per_process=args.nodes_per_process,
                      domain=args.domain, discovery=args.discovery, executor=args.executor,
                      extra_info={"variant": variant, "config": str(args.config)}, part=part,
                      discovery_server=getattr(args, "discovery_server", None),
                      start_discovery_server=getattr(args, "start_discovery_server", False),
                      transport=args.transport, split_s=args.bag_split, faults=faults,
                      node_timeout_s=args.node_timeout, delay_ms=args.delay,
                      respawn_after_s=args.respawn_after if args.respawn else None,
                      loss_pct=o["loss_pct"], rt_priority=o["rt_priority"], intra_process=args.intra_process)
    timing = out["timing"]
    if part is not None and RECORDER_NODE not in part:  # the recorder's host scores the bag
        record = {"variant": variant, "mode": args.mode, "scenario": scenario.name, "part": sorted(part),
                  "wall_s": timing.get("mission_wall_s"), "startup_s": timing.get("startup_s"),
                  "domain": out["domain"], "steps": scenario.steps,
                  **record_fields(merge(Health(), node_health(out["reports"])))}
        (Path(out["run_dir"]) / "result.json").write_text(json.dumps(record | {"reports": out["reports"]}, indent=2))
        return record
    dropped = dict(next((r.get("dropped") or {} for r in out["reports"] if r.get("role") == "clock"), {}))
    killed = {n for f in out.get("faults", []) if f["fault"] == "kill" for n in f.get("nodes", [])}
    lost = {int(n.split("_")[1]) - 1 for n in set(dropped) | killed if n.startswith("uav_")}
    metrics = score_bag(bag, lost)
    delivery = recorded_vs_sent(out["reports"], scenario, args.mode, killed)
    record: dict[str, Any] = {"variant": variant, "mode": args.mode, "scenario": scenario.name,
                              "n_uavs": scenario.n, "steps": scenario.steps,
                              "wall_s": timing.get("stepping_wall_s", timing.get("mission_wall_s")),
                              "startup_s": timing.get("startup_s"), "bag": str(bag), "domain": out["domain"],
                              "tuned": str(tuned_used) if tuned_used else None}
    record.update({k: metrics[k] for k in METRIC_KEYS})
    record.update(record_fields(merge(metrics["health"], node_health(out["reports"]))))
    record["recorded_pct"] = delivery["total_pct"]
    if args.mode == "realtime":  # how well the wall clock was kept, and how fast messages went
        missed, planned = latency.missed_periods(out["reports"], scenario.steps)
        record["missed_periods_pct"] = 100.0 * missed / planned if planned else None
        lat = out.get("latency_ms") or {}
        record["latency_p50_ms"], record["latency_p99_ms"] = lat.get("p50"), lat.get("p99")
    if out.get("killed_in_teardown"):  # every report and the bag were in: nothing was lost
        record["killed_in_teardown"] = out["killed_in_teardown"]
    if args.delay:
        record["delay_ms"] = args.delay
        record["delay_emulated"] = "receive path"
    if "loss" in out:  # measured by the nftables counters of the radio hosts
        lo = out["loss"]
        record["loss_pct"] = lo["percent"]
        record["radio_packets"] = lo["radio_packets"]
        seen = lo["radio_packets"]
        record["radio_dropped_pct"] = 100.0 * lo["dropped_packets"] / seen if seen else None
    if faults or dropped:
        record["faults"] = [f"{f.kind}:{f.node}@step {f.step}" for f in faults]
        record["dropped"] = dict(dropped)  # lockstep: node -> the step the clock gave up on it
        record["killed"] = sorted(killed)
        record["scored_uavs"] = scenario.n - len(lost)
        respawns = [f for f in out.get("faults", []) if f["fault"] == "respawn"]
        if respawns:  # scored without them (they have a gap); here is how each one came back
            per_uav = metrics["final_task_error_per_uav_m"]
            rejoined = {n: k for r in out["reports"] if r.get("role") == "uav"
                        for k, n, what in r.get("source_events", []) if what == "rejoined"}
            record["respawned"] = {f["nodes"][0]: {
                "rejoin_step": rejoined.get(f["nodes"][0]), "state_from_step": f["state_step"],
                "final_task_error_m": per_uav[int(f["nodes"][0].split("_")[1]) - 1]} for f in respawns}
    (Path(out["run_dir"]) / "result.json").write_text(json.dumps(
        {k: _json_value(v) for k, v in record.items()} | {"recorded_vs_sent": delivery, "reports": out["reports"],
                                                           "fault_events": out.get("faults", [])},
        indent=2))
    return record


def recorded_vs_sent(reports: list[dict], scenario: Any, mode: str, killed: set[str] = frozenset()) -> dict[str, Any]:
    """Per topic: what the nodes say they sent, what the recorder holds, and the ratio.

    killed: nodes a fault killed. Their process reports nothing, so what they sent is
    unknown (a respawned process reports only its own part): no ratio for their topics.
    """
    from uav_msgs_py.topics import DIAGNOSTICS, all_topics, expected_sender

    sent: dict[str, int] = {}
    recorded: dict[str, int] = {}
    for rep in reports:
        if rep.get("role") == "recorder":
            recorded = dict(rep.get("recorded", {}))
        else:
            for t, n in (rep.get("sent") or {}).items():
                sent[t] = sent.get(t, 0) + int(n)
    topics = {t: {"sent": sent.get(t, 0), "recorded": recorded.get(t, 0)} for t in all_topics(scenario.n,
                                                                                             mode == "lockstep")}
    for t, v in topics.items():
        v["pct"] = 100.0 * v["recorded"] / v["sent"] if v["sent"] and expected_sender(t) not in killed else None
    # a node killed by a fault reports nothing: its topics have no sent count and stay out, and
    # so does /diagnostics, which holds its messages too
    if (killed or any(v["recorded"] and not v["sent"] for v in topics.values())) and DIAGNOSTICS in topics:
        topics[DIAGNOSTICS]["pct"] = None
    known = [v for v in topics.values() if v["sent"] and v["pct"] is not None]
    total_sent = sum(v["sent"] for v in known)
    total_pct = 100.0 * sum(v["recorded"] for v in known) / total_sent if total_sent else None
    return {"total_pct": total_pct, "topics": topics}


def rt_priority_option(args: argparse.Namespace) -> int | None:
    """--rt-priority P: 1..99, and a process allowed to use SCHED_FIFO (root or CAP_SYS_NICE)."""
    import os

    prio = getattr(args, "rt_priority", None)
    if prio is None:
        return None
    if not hasattr(os, "SCHED_FIFO"):
        raise ConfigError("--rt-priority", "", "SCHED_FIFO is not available on this system")
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not low <= prio <= high:
        raise ConfigError("--rt-priority", "", f"must be {low}..{high}, got {prio}")
    if not sched_fifo_allowed(prio):
        raise ConfigError("--rt-priority", "", "SCHED_FIFO needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO "
                          f"of at least {prio}")
    return prio


def sched_fifo_allowed(prio: int) -> bool:
    """Whether this process (and so the workers it starts) may run under SCHED_FIFO at
    `prio`: tried here, then changed back."""
    import os

    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except PermissionError:
        return False
    os.sched_setscheduler(0, policy, param)
    return True


def needs_process_per_node(args: argparse.Namespace) -> bool:
    """Faults act on whole processes, --loss on the links between them, and a multi-host
    run places nodes by host: those need one process per node. Anything else runs fastest
    with every node in one process (Speed in the README: at every N measured)."""
    return bool(getattr(args, "fault", None) or getattr(args, "loss", None) is not None
                or getattr(args, "only", None) or getattr(args, "role", None))


def multi_host_options(args: argparse.Namespace, scenario: Any) -> set[str] | None:
    """Check --only/--role/--discovery-server; the node names of this host's part, or None."""
    import re

    from uav_sim.core.plan import select_part

    only = [n for x in getattr(args, "only", None) or [] for n in x.split(",") if n]
    roles = [r for x in getattr(args, "role", None) or [] for r in x.split(",") if r]
    part = select_part(scenario, args.mode, only, roles)
    server = getattr(args, "discovery_server", None)
    if server is not None and not re.fullmatch(r"[A-Za-z0-9.\-]+:\d{1,5}", server):
        raise ConfigError("--discovery-server", "", f"expected HOST:PORT, got {server!r}")
    if getattr(args, "start_discovery_server", False) and server is None:
        raise ConfigError("--start-discovery-server", "", "give the address with --discovery-server HOST:PORT")
    if part is not None and args.domain is None:
        raise ConfigError("--domain", "", "a partial run (--only/--role) needs --domain N, the same on every host")
    return part


def fault_options(args: argparse.Namespace, scenario: Any) -> list:
    """--fault specs -> Faults (lockstep or realtime only; exit 2 for a malformed one)."""
    from uav_sim.core.faults import parse_fault
    from uav_sim.core.plan import mission_plan

    specs = getattr(args, "fault", None) or []
    if not math.isfinite(args.node_timeout) or args.node_timeout <= 0:
        raise ConfigError("--node-timeout", "", f"must be a positive number of seconds, got {args.node_timeout}")
    if not math.isfinite(args.delay) or not 0 <= args.delay <= 10_000:
        raise ConfigError("--delay", "", f"must be 0..10000 ms, got {args.delay}")
    names = [p.name for p in mission_plan(scenario, args.mode) if p.role in ("uav", "leader")]
    faults = [parse_fault(spec, names, scenario.dt, scenario.steps) for spec in specs]
    if faults and args.nodes_per_process != 1:
        raise ConfigError("--fault", "", "faults act on whole processes: use --nodes-per-process 1")
    if len({(f.kind, f.node) for f in faults}) < len(faults):
        raise ConfigError("--fault", "", "one fault of each kind per node")
    if getattr(args, "respawn", False):
        respawn_options(args, scenario, faults)
    return faults


def loss_options(args: argparse.Namespace, part: set[str] | None) -> int | None:
    """--loss P: 0..100, the whole mission on this host, and a machine that can do it."""
    loss = getattr(args, "loss", None)
    if loss is None:
        return None
    if not 0 <= loss <= 100:
        raise ConfigError("--loss", "", f"a percentage 0..100, got {loss}")
    if part is not None or getattr(args, "discovery_server", None):
        raise ConfigError("--loss", "", "lossy links are built on this host: no --only/--role/--discovery-server")
    if args.nodes_per_process == "all":
        raise ConfigError("--loss", "", "loss acts on the links between processes: not with --nodes-per-process all")
    from uav_sim.ros.transport.netns import check_support

    check_support()
    return loss


def respawn_options(args: argparse.Namespace, scenario: Any, faults: list) -> None:
    """--respawn needs a killed UAV, the recorder here, and a rejoin step inside the mission."""
    kills = [f for f in faults if f.kind == "kill"]
    if not kills:
        raise ConfigError("--respawn", "", "nothing to respawn: add a kill fault, e.g. --fault kill:uav_4@6.0")
    if any(not f.node.startswith("uav_") for f in kills):
        raise ConfigError("--respawn", "", "only UAV nodes rejoin from their neighbours; the virtual leader "
                          "has no neighbours to take its state from")
    if getattr(args, "only", None) or getattr(args, "role", None):
        raise ConfigError("--respawn", "", "a respawn needs the whole mission on this host (no --only/--role)")
    after = args.respawn_after
    if not (math.isfinite(after) and after >= 2 * scenario.dt):
        raise ConfigError("--respawn-after", "", f"must be at least 2 steps ({2 * scenario.dt:g} s), got {after}")
    for f in kills:
        if f.step + round(after / scenario.dt) > scenario.steps:
            raise ConfigError("--respawn-after", "", f"{f.node} would rejoin after the end of the mission")


def _print_table(record: dict[str, Any]) -> None:
    width = max(len(k) for k in record)
    for k, v in record.items():
        print(f"{k:<{width}}  {fmt(v)}")


GRAPH_ONLY = {"fault": "--fault", "respawn": "--respawn", "delay": "--delay", "loss": "--loss",
              "rt_priority": "--rt-priority", "only": "--only", "role": "--role"}


def refuse_graph_options_inproc(args: argparse.Namespace) -> None:
    """Options that act on the ROS 2 graph are an error in --mode inproc, not ignored."""
    if args.mode != "inproc":
        return
    given = [flag for attr, flag in GRAPH_ONLY.items() if getattr(args, attr, None)]  # unset: None, False, 0, []
    if given:
        raise ConfigError(given[0], "", "acts on the ROS 2 node graph: give --mode lockstep or realtime")


def _cmd_run(args: argparse.Namespace) -> int:
    refuse_graph_options_inproc(args)
    if args.mode == "inproc":
        record = run_inproc(args.config, args.variant, args.set, args.tuned)
    else:
        if not args.bag:
            raise ConfigError("--bag", "", f"--mode {args.mode} records a bag: give --bag DIR")
        options = checked_graph_run(args, args.variant)  # everything checked before the old bag goes
        prepare_bag(args.bag, args.overwrite)
        record = run_distributed(args, args.variant, args.bag, options)
    if args.json:
        print(json.dumps({k: _json_value(v) for k, v in record.items()}))
    else:
        _print_table(record)
    return warn_unhealthy([record])


def _no_file_above(path: Path, flag: str) -> None:
    """A file where a folder of `path` must be: refused in one line (ConfigError)."""
    for parent in path.absolute().parents:
        if parent.exists() and not parent.is_dir():
            raise ConfigError(flag, "", f"{parent} is a file, so {path} cannot be written")


def check_output_file(out: str, flag: str = "--out") -> None:
    """An output file's path: not a directory, and no file where a folder must be (ConfigError)."""
    path = Path(out)
    _no_file_above(path, flag)
    if path.is_dir():
        raise ConfigError(flag, "", f"{path} is a directory; give a file name")


def check_output_dir(out: str, flag: str = "--out") -> None:
    """An output folder's path: not a file, and no file where a folder must be (ConfigError)."""
    path = Path(out)
    _no_file_above(path, flag)
    if path.exists() and not path.is_dir():
        raise ConfigError(flag, "", f"{path} is a file; give a folder")


def check_bag(bag: str, overwrite: bool) -> list:
    """The bag directory and its .run folder that --overwrite may replace (ConfigError if it
    may not): only what a previous run of ours wrote there (our scenario.yaml, run.json)."""
    from uav_sim.ros.launch.orchestrator import run_directory

    check_output_dir(bag, "--bag")
    path = Path(bag)
    run_dir = run_directory(path)
    if not path.exists() and not run_dir.exists():
        return []
    if not overwrite:
        raise ConfigError("--bag", "", f"{path} exists already (give --overwrite to replace it)")
    targets = []
    for target, marker in ((path, "scenario.yaml"), (run_dir, "run.json")):
        if target.exists():
            if not (target / marker).exists():
                raise ConfigError("--bag", "", f"{target} exists and is not a run of uav-formation; not removing it")
            targets.append(target)
    return targets


def prepare_bag(bag: str, overwrite: bool) -> None:
    """Refuse an existing bag directory unless --overwrite, then remove the previous run's."""
    import shutil

    for target in check_bag(bag, overwrite):
        shutil.rmtree(target)


def _cmd_compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from uav_sim.config.variants import load_variant

    refuse_graph_options_inproc(args)
    records = []
    name = load_variant(args.config, "ref_pd", args.set, args.tuned)[0].name
    bags, options = {}, {}
    if args.mode != "inproc":  # every variant's options and bag checked before any run or removal
        for variant in VARIANTS:
            bags[variant] = str(Path(args.runs) / name / f"{variant}-{args.mode}")
            if not Path(bags[variant]).resolve().is_relative_to(Path(args.runs).resolve()):
                raise ConfigError("--runs", "", f"{bags[variant]} would be outside {args.runs}")
            options[variant] = checked_graph_run(args, variant)
            check_bag(bags[variant], args.overwrite)
    for variant in tqdm(VARIANTS, desc="variants", unit="run", file=sys.stderr, disable=args.quiet):
        if args.mode == "inproc":
            records.append(run_inproc(args.config, variant, args.set, args.tuned))
        else:
            prepare_bag(bags[variant], args.overwrite)
            records.append(run_distributed(args, variant, bags[variant], options[variant]))
    if args.json:
        print(json.dumps([{k: _json_value(v) for k, v in r.items()} for r in records]))
        return warn_unhealthy(records)
    print(f"Scenario {records[0]['scenario']} ({args.config}), mode {args.mode}, "
          f"{records[0]['n_uavs']} UAVs, {records[0]['steps']} steps\n")
    print(comparison_markdown([(r["variant"], r) for r in records]))
    tuned = next((r["tuned"] for r in records if r["variant"] == "proposed"), None)
    print("\nproposed: " + (f"tuned parameters from {tuned}" if tuned else
                            "no tuned-parameter file, so it equals ref_pd"))
    print("Paper columns: Huang et al. 2024, Table 2 (MATLAB, loosely defined; compare trends).")
    if args.mode != "inproc":
        print("\nBags (score one again with `uav-formation score BAG`):")
        for r in records:
            print(f"  {r['variant']:<16} {r['bag']}   (stepping {r['wall_s']:.2f} s, start-up {r['startup_s']:.2f} s)")
    return warn_unhealthy(records)


def graph_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--nodes-per-process", default="auto", metavar="K|all|auto",
                   help="pack K UAV nodes into one process and executor; all: every node of the mission in "
                        "one process (its nodes hand their messages over directly: the fastest layout); "
                        "auto (default): all, or 1 with --fault, --loss, --only or --role, which need a process "
                        "per node")
    p.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: a free one)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing bag of a previous run")
    p.add_argument("--discovery", choices=("localhost", "subnet"), default="localhost",
                   help="DDS discovery range (default localhost, so parallel runs never cross-talk)")
    p.add_argument("--rt-priority", type=int, metavar="P",
                   help="run the node processes under SCHED_FIFO at priority P (1..99; root or CAP_SYS_NICE): "
                        "other processes no longer delay a realtime tick")
    p.add_argument("--executor", choices=("single", "events"), default="events",
                   help="rclpy executor of the worker processes (default events: the EventsExecutor "
                        "keeps realtime periods steady; single: rclpy's SingleThreadedExecutor)")
    p.add_argument("--intra-process", choices=("on", "off"), default="on",
                   help="on (default): with every node in one process, the nodes hand their messages to each "
                        "other directly, as rclcpp's intra-process communication does, and a topic goes through "
                        "DDS only while a reader in another process (topic echo) is matched; off: every message "
                        "goes through Fast DDS (other layouts always do)")
    p.add_argument("--fault", action="append", metavar="SPEC",
                   help="inject a fault: kill:uav_4@6.0 (SIGKILL at mission time 6 s) or pause:uav_1@6.0+1.0 "
                        "(SIGSTOP for 1 s of wall time); repeatable")
    p.add_argument("--delay", type=float, default=0.0, metavar="MS",
                   help="delay every message a UAV or the leader receives by MS milliseconds (emulated in the "
                        "nodes' receive path: this kernel has no delay queue)")
    p.add_argument("--respawn", action="store_true",
                   help="restart every UAV node a kill fault took down; it rejoins from its neighbours' "
                        "consensus and max-distance state --respawn-after seconds of mission time later")
    p.add_argument("--respawn-after", type=float, default=1.0, metavar="S",
                   help="mission time between a kill and the respawned node's first step (default 1)")
    p.add_argument("--loss", type=int, default=None, metavar="P",
                   help="drop P %% of the UDP packets between UAVs and the leader: every such node runs in its "
                        "own network namespace behind an nftables rule (root; forces UDP and subnet discovery)")
    p.add_argument("--node-timeout", type=float, default=2.0, metavar="S",
                   help="lockstep: the clock drops a node that sends nothing for a step for S seconds (default 2)")
    p.add_argument("--bag-split", type=float, default=2.0, metavar="S",
                   help="start a new bag file every S seconds of mission time (default 2; a crash loses at "
                        "most the open file's last chunk)")
    p.add_argument("--transport", choices=("default", "udp"), default="default",
                   help="Fast DDS transports: default (shared memory on one host, UDP between hosts) "
                        "or udp only (every message crosses the network stack)")


def part_options(p: argparse.ArgumentParser) -> None:
    """Running a part of the graph here, the rest on other hosts of the same domain."""
    p.add_argument("--only", action="append", metavar="NODE[,NODE]",
                   help="run only these nodes here, e.g. uav_1,uav_2 (the others run elsewhere)")
    p.add_argument("--role", action="append", metavar="ROLE[,ROLE]",
                   help="run only the nodes of these roles here: uav, leader, clock, recorder")
    p.add_argument("--discovery-server", metavar="HOST:PORT",
                   help="discover through a Fast DDS discovery server instead of multicast")
    p.add_argument("--start-discovery-server", action="store_true",
                   help="also start the server (fast-discovery-server from the wheels) at that address")


def _cmd_score(args: argparse.Namespace) -> int:
    from uav_sim.analysis.frames import variant_of
    from uav_sim.analysis.metrics import score_scenario
    from uav_sim.records.bagio import BagError, bag_health, read_bag

    try:
        r = read_bag(args.bag)
    except BagError as exc:
        raise ConfigError(str(args.bag), "", str(exc).removeprefix(f"{args.bag}: ")) from None
    metrics = score_scenario(r.scenario, r.t, r.pos, r.r_d, r.xi_r, r.xi_c, r.dxi_c, r.ddxi_c, r.qp_status)
    record = {"bag": str(args.bag), "variant": variant_of(Path(args.bag)), "scenario": r.scenario.name,
              "n_uavs": r.scenario.n, "steps": r.scenario.steps, **{k: metrics[k] for k in METRIC_KEYS},
              **record_fields(bag_health(r))}
    if args.json:
        print(json.dumps({k: _json_value(v) for k, v in record.items()}))
    else:
        _print_table(record)
    return warn_unhealthy([record])


def _cmd_report(args: argparse.Namespace) -> int:
    from uav_sim.analysis.frames import load_bag
    from uav_sim.analysis.report import write_report
    from uav_sim.records.bagio import BagError

    frames = []
    for bag in args.bags:
        try:
            frames.append(load_bag(bag))
        except BagError as exc:
            raise ConfigError(str(bag), "", str(exc).removeprefix(f"{bag}: ")) from None
    names = {f.scenario.name for f in frames}
    if len(names) > 1:
        listed = ", ".join(sorted(names))
        raise ConfigError("report", "", f"bags of different scenarios ({listed}); report one scenario at a time")
    check_output_dir(args.out)
    files = write_report(frames, Path(args.out))
    print(f"wrote {len(files)} files to {args.out}: report.md and {len(files) - 1} figures")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    import shlex

    from uav_sim.config.scenario import load_scenario
    from uav_sim.tuning.search import tune, write_tuned

    for cfg in args.config:
        load_scenario(cfg)  # bad scenarios stop here, with their one-line error
    if args.workers < 1:
        raise ConfigError("--workers", "", f"must be >= 1, got {args.workers}")
    if args.seed is not None and args.seed < 0:
        raise ConfigError("--seed", "", f"must be >= 0, got {args.seed}")
    check_output_file(args.out)  # before the rollouts, not after
    doc = tune(args.config, args.optimizer, args.budget, args.seed, args.pop_size, args.workers, args.quiet)
    command = "uav-formation " + " ".join(shlex.quote(a) for a in args.argv)
    path = write_tuned(doc, args.out, command)
    t = doc["tuning"]
    print(f"objective {t['objective']:.4g} (ref_pd {t['ref_pd_objective']:.4g}) after {t['rollouts']} rollouts "
          f"in {t['wall_s']} s; wrote {path}")
    return 0


def _target(args: argparse.Namespace):
    from uav_sim.ros.introspect.live import resolve_target

    return resolve_target(args.domain, args.run, args.discovery, args.discovery_server)


def _cmd_topic(args: argparse.Namespace) -> int:
    from uav_sim.ros.introspect import live as ins

    target = _target(args)
    out = sys.stdout
    with ins.inspector(target) as insp:
        if args.topic_command == "list":
            for name, types in ins.topics(insp, args.include_hidden):
                print(f"{name} [{', '.join(types)}]" if args.show_types else name)
        elif args.topic_command == "info":
            print("\n".join(ins.topic_info(insp, args.topic, args.verbose, args.wait)).rstrip())
        elif args.topic_command == "echo":
            count = 1 if args.once else args.count
            n = ins.echo(insp, args.topic, args.field, count, args.timeout, out.write, args.wait)
            out.flush()
            if count is not None and n < count:
                print(f"uav-formation: {args.topic}: {n} of {count} messages before the timeout", file=sys.stderr)
                return 1
        else:  # hz
            if args.window < 2:
                raise ConfigError("--window", "", f"must be >= 2, got {args.window}")
            st = ins.hz(insp, args.topic, args.window, args.duration, lambda t: (out.write(t), out.flush()),
                        args.wait)
            if st is None:
                print(f"uav-formation: {args.topic}: fewer than 3 messages received", file=sys.stderr)
                return 1
    return 0


def _cmd_node(args: argparse.Namespace) -> int:
    from uav_sim.ros.introspect import live as ins

    with ins.inspector(_target(args)) as insp:
        for name in ins.nodes(insp, args.include_hidden):
            print(name)
    return 0


def _cmd_graph(args: argparse.Namespace) -> int:
    import json as _json

    from uav_sim.config.scenario import load_scenario
    from uav_sim.ros.introspect import live as ins

    target = _target(args)
    mode = args.graph_mode
    if args.config:
        scenario = load_scenario(args.config)
    elif target.run_dir is not None:
        scenario = load_scenario(target.run_dir / "scenario.yaml")
        info = _json.loads((target.run_dir / "run.json").read_text())
        mode = mode or info.get("mode")
    else:
        raise ConfigError("graph", "", f"no run directory of domain {target.domain} found; pass --config or --run")
    mode = mode or "lockstep"
    from uav_sim.core.plan import mission_plan

    with ins.inspector(target, {p.name for p in mission_plan(scenario, mode)}) as insp:
        diff = ins.compare_links(ins.expected_links(scenario, mode), ins.live_links(insp))
    if args.json:
        print(_json.dumps({"domain": target.domain, "ok": diff.ok, "absent": diff.absent, "extra": diff.extra,
                           "links": {u: {"heard": h, "missing": m, "unexpected": x} for u, h, m, x in diff.rows}},
                          indent=2))
    else:
        print("\n".join(ins.format_graph(diff, target.domain)))
    return 0 if diff.ok else 1


def _cmd_bag(args: argparse.Namespace) -> int:
    from uav_sim.records.splitbag import recover

    try:
        rep = recover(Path(args.bag))
    except ValueError as exc:
        raise ConfigError(str(args.bag), "", str(exc).removeprefix(f"{args.bag}: ")) from None
    cut = (f"; rewrote {', '.join(rep.cut_files)} from its complete chunks ({rep.kept_from_cut} messages kept, "
           "the original kept as .mcap.cut)") if rep.cut_files else "; no file was cut short"
    print(f"{args.bag}: {rep.messages} messages in {rep.files} files, metadata.yaml rewritten{cut}")
    return 0


def _cmd_scenario(args: argparse.Namespace) -> int:
    """scenario new: generate, check by loading it back, then write (never overwrite silently)."""
    import yaml

    from uav_sim.config.generate import new_scenario
    from uav_sim.config.scenario import load_scenario

    out = Path(args.out)
    check_output_file(args.out)
    if out.exists() and not args.overwrite:
        raise ConfigError("--out", "", f"{out} exists already (give --overwrite to replace it)")
    if args.name is not None and not args.name.strip():
        raise ConfigError("--name", "", "is empty; leave it out for the default <shape><n>-<graph>")
    try:
        doc = new_scenario(args.n, args.shape, args.spacing, args.graph, args.seed, args.vehicle, args.name)
    except ValueError as exc:
        raise ConfigError("scenario new", "", str(exc)) from None
    command = " ".join(["uav-formation scenario new", f"--n {args.n}", f"--shape {args.shape}",
                        f"--spacing {args.spacing:g}", f"--graph {args.graph}", f"--seed {args.seed}"])
    text = f"# Generated by `{command}`.\n" + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    tmp = out.with_name(out.name + ".tmp")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    tmp.write_text(text)
    try:
        s = load_scenario(tmp)  # what we write must load like any scenario
    except ConfigError:
        tmp.unlink()
        raise
    tmp.replace(out)
    rho = s.stability.spectral_radius
    switched = f", consensus.rate_self_weight auto = {s.rate_self_weight:g} (the plain law: " \
        f"{s.stability.plain_spectral_radius:.4f})" if s.rate_self_weight else ""
    print(f"{out}: {s.n} UAVs ({args.shape}, {len(doc['graph']['edges'])} links, leader at UAV "
          f"{doc['graph']['leader'][0]}), {s.duration:g} s; discrete consensus spectral radius {rho:.4f}{switched}")
    if rho >= 1.0:
        print(f"uav-formation: warning: the discrete consensus diverges on this graph at kappa {s.kappa:g} "
              f"(spectral radius {rho:.4f} >= 1); more links (--graph random) or fewer UAVs may fix it",
              file=sys.stderr)
    return 0


def inspect_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--domain", type=int, help="ROS_DOMAIN_ID of the mission (default: --run, $ROS_DOMAIN_ID, "
                                               "or the newest live run under ./runs)")
    p.add_argument("--run", help="run directory of the mission (runs/<bag>.run); its run.json names the domain")
    p.add_argument("--discovery", choices=("localhost", "subnet"), help="discovery range (default: the run's)")
    p.add_argument("--discovery-server", metavar="HOST:PORT", help="its discovery server (default: the run's)")


def unstable_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-unstable", action="store_true",
                   help="fly a consensus setting that diverges (for the ablation; same as "
                        "--set consensus.allow_unstable=true)")


def _cmd_check(args: argparse.Namespace) -> int:
    """check: what a user needs before flying (uav_sim.config.preflight); exit 1 if it cannot fly well."""
    from uav_sim.config.preflight import format_preflight, preflight
    from uav_sim.config.variants import load_variant

    scenario, _ = load_variant(args.config, args.variant, args.set, args.tuned)
    f = preflight(scenario)
    if args.json:
        print(json.dumps({"scenario": scenario.name, "variant": args.variant, "law": scenario.law,
                          "spectral_radius": f.spectral_radius, "margin": 1.0 - f.spectral_radius,
                          "plain_spectral_radius": f.plain_spectral_radius, "rate_self_weight": f.rate_self_weight,
                          "rate_self_weight_auto": f.weight_auto, "authority_up": f.authority_up.tolist(),
                          "authority_down": f.authority_down.tolist(), "usable_fraction": f.usable_fraction,
                          "peak_demand": f.peak_demand.tolist(), "demand_ratio": f.demand_ratio.tolist(),
                          "demand_over_s": f.demand_over_s, "governor": f.governor,
                          "corrected_steps": f.corrected_steps, "slowed_steps": f.slowed_steps,
                          "failed_steps": f.failed_steps, "max_lag_m": f.max_lag_m, "max_lag_rad": f.max_lag_rad,
                          "final_lag_m": f.final_lag_m}))
    else:
        print("\n".join(format_preflight(scenario, args.variant, f)))
    problems = (["the consensus diverges"] if not f.stable else []) + \
        ([f"the governor failed on {f.failed_steps} steps"] if f.failed_steps else [])
    for problem in problems:
        print(f"uav-formation: warning: {args.config}: {problem}", file=sys.stderr)
    return EXIT_UNHEALTHY if problems else 0


class OneLineParser(argparse.ArgumentParser):
    """argparse's errors in one line (its default prints the whole usage first), exit code 2;
    the subcommands' parsers are made of this class too."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="uav-formation", description=__doc__.splitlines()[0], epilog=EXIT_CODES,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--config", required=True, help="scenario YAML file")
        p.add_argument("--mode", choices=MODES, default="inproc",
                       help="inproc: the in-process engine; lockstep / realtime: the ROS 2 node graph")
        p.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                       help="override a scenario key (YAML value), e.g. consensus.kappa=8")
        p.add_argument("--tuned", help="tuned-parameter file for --variant proposed")
        p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
        unstable_option(p)

    epilog = {"epilog": EXIT_CODES, "formatter_class": argparse.RawDescriptionHelpFormatter}
    run = sub.add_parser("run", help="run one variant and print its metrics", **epilog)
    common(run)
    graph_options(run)
    part_options(run)
    run.add_argument("--variant", choices=VARIANTS, default="ref_pd")
    run.add_argument("--bag", help="bag directory to record (lockstep, realtime); must not exist")
    run.set_defaults(func=_cmd_run)

    cmp_ = sub.add_parser("compare", help="run every variant and print the Table-2 comparison", **epilog)
    common(cmp_)
    graph_options(cmp_)
    cmp_.add_argument("--runs", default="runs", help="folder for the bags of lockstep/realtime runs (default runs)")
    cmp_.add_argument("--quiet", action="store_true", help="no progress bar")
    cmp_.set_defaults(func=_cmd_compare)

    check = sub.add_parser("check", help="before flying: consensus stability, authority, the manoeuvre's demand, "
                                         "what the reference controller will slow", **epilog)
    check.add_argument("config", help="scenario YAML file")
    check.add_argument("--variant", choices=VARIANTS, default="ref_pd", help="variant to check (default ref_pd)")
    check.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                       help="override a scenario key (YAML value)")
    check.add_argument("--tuned", help="tuned-parameter file for --variant proposed")
    check.add_argument("--json", action="store_true", help="one JSON object on stdout")
    unstable_option(check)
    check.set_defaults(func=_cmd_check)

    score = sub.add_parser("score", help="metrics and health of a recorded bag (no ROS needed)", **epilog)
    score.add_argument("bag", help="bag directory written by a lockstep or realtime run")
    score.add_argument("--json", action="store_true", help="one JSON object on stdout")
    score.set_defaults(func=_cmd_score)

    tune = sub.add_parser("tune", help="tune the cooperation parameters by in-process rollouts")
    tune.add_argument("--config", action="append", required=True, help="scenario YAML (repeat for several)")
    tune.add_argument("--optimizer", default="aasca-robust",
                      choices=("aasca", "aasca-robust", "de", "cmaes", "random"))
    tune.add_argument("--budget", type=int, default=600, help="rollouts (objective evaluations)")
    tune.add_argument("--seed", type=int, default=1)
    tune.add_argument("--pop-size", type=int, default=20)
    tune.add_argument("--workers", type=int, default=2, help="processes for the rollouts")
    tune.add_argument("--out", required=True, help="tuned-parameter YAML to write")
    tune.add_argument("--quiet", action="store_true", help="no progress bar")
    tune.set_defaults(func=_cmd_tune)

    report = sub.add_parser("report", help="paper-style figures and a markdown report from bags")
    report.add_argument("bags", nargs="+", help="bag directories (runs of one scenario)")
    report.add_argument("--out", required=True, help="folder for report.md and the PNG figures")
    report.set_defaults(func=_cmd_report)

    topic = sub.add_parser("topic", help="inspect the topics of a running mission (like ros2 topic)")
    tsub = topic.add_subparsers(dest="topic_command", required=True)
    t_list = tsub.add_parser("list", help="topic names")
    t_list.add_argument("-t", "--show-types", action="store_true", help="with their message types")
    t_list.add_argument("--include-hidden", action="store_true", help="also topics with a '_' name part")
    t_echo = tsub.add_parser("echo", help="print messages as YAML")
    t_echo.add_argument("topic")
    t_echo.add_argument("--once", action="store_true", help="one message, then exit")
    t_echo.add_argument("--count", type=int, help="this many messages, then exit")
    t_echo.add_argument("--field", help="print only this field, e.g. pose.pose.position or position.0")
    t_echo.add_argument("--timeout", type=float, help="give up after this many seconds")
    t_hz = tsub.add_parser("hz", help="receive rate and period statistics")
    t_hz.add_argument("topic")
    t_hz.add_argument("--window", type=int, default=10000, help="messages in the statistics window")
    t_hz.add_argument("--duration", type=float, help="stop after this many seconds (default: Ctrl-C)")
    t_info = tsub.add_parser("info", help="type, publisher and subscription counts, QoS")
    t_info.add_argument("topic")
    t_info.add_argument("-v", "--verbose", action="store_true", help="every endpoint with its QoS")
    for p in (t_list, t_echo, t_hz, t_info):
        inspect_options(p)
        p.add_argument("--wait", type=float, default=6.0, help="seconds to wait for the topic to appear")
        p.set_defaults(func=_cmd_topic)

    node = sub.add_parser("node", help="inspect the nodes of a running mission (like ros2 node)")
    nsub = node.add_subparsers(dest="node_command", required=True)
    n_list = nsub.add_parser("list", help="node names")
    n_list.add_argument("--include-hidden", action="store_true")
    inspect_options(n_list)
    n_list.set_defaults(func=_cmd_node)

    bag = sub.add_parser("bag", help="bag maintenance")
    bsub = bag.add_subparsers(dest="bag_command", required=True)
    b_rec = bsub.add_parser("recover", help="make a bag cut short by a crash readable (keeps every complete chunk)")
    b_rec.add_argument("bag", help="bag directory")
    b_rec.set_defaults(func=_cmd_bag)

    scen = sub.add_parser("scenario", help="scenario files")
    ssub = scen.add_subparsers(dest="scenario_command", required=True)
    s_new = ssub.add_parser("new", help="generate a scenario: N UAVs in a shape, a graph, the paper's manoeuvre")
    from uav_sim.config.generate import GRAPHS, SHAPES

    s_new.add_argument("--n", type=int, required=True, help="number of UAVs")
    s_new.add_argument("--shape", choices=SHAPES, default="line")
    s_new.add_argument("--spacing", type=float, default=0.8, help="distance between neighbours, m (default 0.8)")
    s_new.add_argument("--graph", choices=GRAPHS, default="tree", help="communication graph (default tree)")
    s_new.add_argument("--seed", type=int, default=0, help="seed of the random graph")
    s_new.add_argument("--vehicle", default="drones2024", help="vehicle preset (default drones2024)")
    s_new.add_argument("--name", help="scenario name (default <shape><n>-<graph>)")
    s_new.add_argument("--out", required=True, help="scenario file to write")
    s_new.add_argument("--overwrite", action="store_true", help="replace an existing file")
    s_new.set_defaults(func=_cmd_scenario)

    graph = sub.add_parser("graph", help="the live consensus graph against the scenario's edges")
    inspect_options(graph)
    graph.add_argument("--config", help="scenario to compare with (default: the run directory's)")
    graph.add_argument("--mode", dest="graph_mode", choices=("lockstep", "realtime"),
                       help="mission mode (default: the run's)")
    graph.add_argument("--json", action="store_true", help="the comparison as JSON instead of text")
    graph.set_defaults(func=_cmd_graph)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # what a tuned file says made it
    if getattr(args, "allow_unstable", False):  # a scenario key: nodes and bags carry it
        args.set.append("consensus.allow_unstable=true")
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"uav-formation: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("uav-formation: interrupted; processes stopped, the bag was closed", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `uav-formation topic echo ... | head`: the reader left, not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a path that cannot be read or written: the user's to fix, in one line
        where = f": {exc.filename}" if exc.filename else ""
        print(f"uav-formation: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        from uav_sim.ros.launch.orchestrator import MissionError

        if isinstance(exc, MissionError):
            print(f"uav-formation: mission failed: {exc}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":
    sys.exit(main())
