"""Run a checked mission as a ROS 2 node graph, score its bag, and write its RunRecord.

The record joins the bag's metrics (scored offline, like `uav-formation score`) with what
the nodes reported: their own health, what they sent against what the recorder holds, and
the faults that happened.
"""

from __future__ import annotations

import threading
from collections.abc import Collection
from typing import TYPE_CHECKING, Any

from uav_sim.app.record import RunRecord, metric_keys
from uav_sim.config.options import Mode, Role

if TYPE_CHECKING:
    from uav_sim.app.checks import MissionPlan
    from uav_sim.config.scenario import Scenario
    from uav_sim.core.health import Health


def run_graph(plan: MissionPlan, cancel: threading.Event | None = None) -> RunRecord:
    """Fly a checked lockstep or realtime mission (its bag must not exist); the record is
    written to result.json in the run directory too. cancel: set it to stop the mission
    (MissionStopped)."""
    from uav_msgs_py.topics import RECORDER_NODE
    from uav_sim.app import kernel_cache
    from uav_sim.ros.launch.orchestrator import run_mission

    if not kernel_cache.cached():  # the first run after an install: compile once, not in every worker
        kernel_cache.prime(plan.scenario, plan.options.variant)
    out = run_mission(plan.scenario, plan.options, faults=plan.faults, part=plan.part, cancel=cancel)
    if plan.part is not None and RECORDER_NODE not in plan.part:
        record = partial_record(plan, out)
    else:
        record = graph_record(plan, out)
    record.write(out["run_dir"])
    return record


def node_health(reports: list[dict]) -> dict[str, Health]:
    """What each node said of its own health at the end of a graph run (its report's "health"),
    unhealthy too when another process published on one of its inputs (second_publishers)."""
    from uav_sim.core.health import Health

    out = {}
    for r in reports:
        if isinstance(r.get("health"), dict):
            h = Health.from_dict(r["health"])
            intruders = second_publishers([r])
            out[r["node"]] = Health(False, (*intruders, *h.reasons)) if intruders else h
    return out


def second_publishers(reports: list[dict]) -> tuple[str, ...]:
    """One reason per UAV input topic that had a publisher besides its owner (seen by any node;
    a node does not count a respawn's standby of the owner, ros.nodes.mission_node)."""
    seen: dict[str, int] = {}
    for r in reports:
        for topic, n in (r.get("extra_publishers") or {}).items():
            seen[topic] = max(seen.get(topic, 0), int(n))
    return tuple(f"second publisher on {t} ({n} besides its owner): another process claims its name"
                 for t, n in sorted(seen.items()) if n > 0)


def run_health(offline: Health, reports: list[dict]) -> Health:
    """The run's verdict (core.health.merge of the offline one and the nodes'), with every second
    publisher on a UAV input topic first among the reasons, however many others there are."""
    from uav_sim.core.health import Health, merge

    merged = merge(offline, node_health(reports))
    intruders = second_publishers(reports)
    rest = tuple(r for r in merged.reasons if not any(r.endswith(i) for i in intruders))
    return Health(merged.healthy and not intruders, (*intruders, *rest))


def killed_nodes(out: dict[str, Any]) -> set[str]:
    """The nodes a fault killed during the mission (run_mission's "faults")."""
    return {n for f in out.get("faults", []) if f["fault"] == "kill" for n in f.get("nodes", [])}


def partial_record(plan: MissionPlan, out: dict[str, Any]) -> RunRecord:
    """This host ran a part without the recorder: the record of its nodes (the recorder's host scores the bag)."""
    from uav_sim.core.health import Health, record_fields

    o, s, timing = plan.options, plan.scenario, out["timing"]
    return RunRecord(variant=o.variant, mode=o.mode, scenario=s.name, part=sorted(plan.part), steps=s.steps,
                     wall_s=timing.get("mission_wall_s"), startup_s=timing.get("startup_s"), domain=out["domain"],
                     reports=out["reports"], **record_fields(run_health(Health(), out["reports"])))


def graph_record(plan: MissionPlan, out: dict[str, Any]) -> RunRecord:
    """The record of a mission whose bag this host holds: scored, with delivery, faults and timing."""
    from uav_sim.analysis import latency
    from uav_sim.analysis.bag_score import score_bag
    from uav_sim.core.health import record_fields

    o, s, timing, reports = plan.options, plan.scenario, out["timing"], out["reports"]
    dropped = dict(next((r.get("dropped") or {} for r in reports if r.get("role") == Role.CLOCK), {}))
    killed = killed_nodes(out)
    metrics = score_bag(o.bag)  # over the UAVs that flew every step: those its recorder marked no gap for
    delivery = recorded_vs_sent(reports, s, o.mode, killed)
    record = RunRecord(
        variant=o.variant, mode=o.mode, scenario=s.name, n_uavs=s.n, steps=s.steps,
        wall_s=timing.get("stepping_wall_s", timing.get("mission_wall_s")), startup_s=timing.get("startup_s"),
        bag=str(o.bag), domain=out["domain"], tuned=str(plan.tuned_used) if plan.tuned_used else None,
        metrics={k: metrics[k] for k in metric_keys()},
        **record_fields(run_health(unexplained_gaps(metrics["health"], metrics["gaps"], reports, dropped, killed,
                                                    respawned_nodes(out), {f.node for f in plan.faults},
                                                    o.node_timeout_s), reports)),
        recorded_pct=delivery["total_pct"], cpu_ms_per_step=cpu_per_step(reports, s.steps),
        bag_rejected=metrics["bag_rejected"],
        killed_in_teardown=out.get("killed_in_teardown"),
        delivery=delivery, reports=reports, fault_events=out.get("faults", []))
    if o.mode is Mode.REALTIME:  # how well the wall clock was kept, and how fast messages went
        missed, planned = latency.missed_periods(reports, s.steps)
        record.missed_periods_pct = 100.0 * missed / planned if planned else None
        lat = out.get("latency_ms") or {}
        record.latency_p50_ms, record.latency_p99_ms = lat.get("p50"), lat.get("p99")
    if o.delay_ms:
        record.delay_ms, record.delay_emulated = o.delay_ms, "receive path"
    if "loss" in out:  # measured by the nftables counters of the radio hosts
        lo = out["loss"]
        record.loss_pct, record.radio_packets = lo["percent"], lo["radio_packets"]
        seen = lo["radio_packets"]
        record.radio_dropped_pct = 100.0 * lo["dropped_packets"] / seen if seen else None
    if plan.faults or dropped or metrics["gaps"]:
        _fault_fields(record, plan, out, dropped, killed, metrics)
    return record


def cpu_per_step(reports: list[dict], steps: int) -> dict[str, float] | None:
    """Each process's CPU (its nodes "+"-joined -> ms) a mission step: what it spent from the start
    to its last step, over the mission's steps. None when no report says (an older worker)."""
    by_pid: dict[int, list[dict]] = {}
    for r in reports:
        if r.get("process_pid") is not None and r.get("mission_cpu_s") is not None:
            by_pid.setdefault(int(r["process_pid"]), []).append(r)
    if not by_pid or steps <= 0:
        return None
    return {"+".join(r["node"] for r in rs): round(1e3 * float(rs[0]["mission_cpu_s"]) / steps, 4)
            for rs in by_pid.values()}


def respawned_nodes(out: dict[str, Any]) -> list[str]:
    """The nodes a respawn restarted (the orchestrator's fault log)."""
    return [f["nodes"][0] for f in out.get("faults", []) if f["fault"] == "respawn"]


def unexplained_gaps(offline: Health, gaps: dict[str, list], reports: list[dict], dropped: Collection[str],
                     killed: Collection[str], respawned: Collection[str] = (), faulted: Collection[str] | None = None,
                     node_timeout_s: float | None = None) -> Health:
    """The offline verdict, unhealthy too when a node skipped steps that no fault accounts for: it was
    neither killed nor dropped, and did not report a rejoin after a pause; when a respawned node
    never rejoined; or when the lockstep clock dropped a node that no fault was injected into
    (`faulted`; None: not checked): the others then stepped without its input, and the run is
    no longer the algorithm's (a loaded machine, a --node-timeout too short for it)."""
    from uav_sim.core.health import Health

    rejoined = {r.get("node") for r in reports if r.get("rejoins_after_pause")}
    odd = sorted(set(gaps) - set(dropped) - set(killed) - rejoined)
    reasons = []
    if faulted is not None and (unfaulted := sorted(set(dropped) - set(faulted))):
        given = f"--node-timeout {node_timeout_s:g} s" if node_timeout_s is not None else "the node timeout"
        first = unfaulted[0]
        reasons.append(f"the clock dropped {len(unfaulted)} node(s) with no fault injected ({first} at step "
                       f"{dropped[first]}{', ...' if len(unfaulted) > 1 else ''}): it sent nothing within {given}")
    reasons += [f"{n} did not publish steps {gaps[n][0][0]}-{gaps[n][0][1]} and no fault explains it" for n in odd]
    reasons += failed_rejoins(reports, respawned)
    return Health(offline.healthy and not reasons, (*offline.reasons, *reasons))


def failed_rejoins(reports: list[dict], respawned: Collection[str]) -> list[str]:
    """A reason for each respawned node that never rejoined: the lockstep clock gave up on it at its
    rejoin step (core.step_rules), or, in realtime, the mission ended before its new process was up."""
    events = [(k, n, what) for r in reports for k, n, what in r.get("source_events", [])]
    rejoined = {n for _, n, what in events if what == "rejoined"}
    given_up = {n: k for k, n, what in events if what == "given up"}
    return [f"{n} was respawned and did not rejoin: " + (f"the clock gave up on it at step {given_up[n]}"
            if n in given_up else "the mission ended before it was up") for n in sorted(set(respawned) - rejoined)]


def _fault_fields(record: RunRecord, plan: MissionPlan, out: dict[str, Any], dropped: dict[str, int],
                  killed: set[str], metrics: dict[str, Any]) -> None:
    """The faults asked for, who the clock dropped, who was killed and scored, and how a respawn came back."""
    record.faults = [f"{f.kind}:{f.node}@step {f.step}" for f in plan.faults]
    record.dropped = dict(dropped)  # lockstep: node -> the step the clock gave up on it
    record.killed = sorted(killed)
    record.scored_uavs = metrics["scored_uavs"]  # the UAVs with no gap (records.gaps)
    record.gaps = metrics["gaps"]
    per_uav = metrics["final_task_error_per_uav_m"]
    paused = {r["node"]: r for r in out["reports"] if r.get("rejoins_after_pause")}
    if paused:  # realtime: resumed far behind, they rejoined (their gap is in `gaps`)
        record.rejoined_after_pause = {n: {
            "rejoins": int(r["rejoins_after_pause"]),
            "rejoin_step": max((k for k, who, what in r.get("source_events", []) if what == "rejoined" and who == n),
                               default=None),
            "final_task_error_m": per_uav[int(n.split("_")[1]) - 1]} for n, r in sorted(paused.items())}
    respawns = [f for f in out.get("faults", []) if f["fault"] == "respawn"]
    if respawns:  # scored without them (they have a gap); here is how each one came back
        rejoined = {n: k for r in out["reports"] if r.get("role") == Role.UAV
                    for k, n, what in r.get("source_events", []) if what == "rejoined"}
        back = {r["node"]: r["took_over"].get("back_after_kill_s") for r in out["reports"] if r.get("took_over")}
        record.respawned = {f["nodes"][0]: {
            "rejoin_step": rejoined.get(f["nodes"][0]), "state_from_step": f["state_step"],
            # realtime: wall seconds from its kill step's due time to its first message again
            "back_after_kill_s": back.get(f["nodes"][0]),
            "final_task_error_m": per_uav[int(f["nodes"][0].split("_")[1]) - 1]} for f in respawns}


def recorded_vs_sent(reports: list[dict], scenario: Scenario, mode: str,
                     killed: set[str] = frozenset()) -> dict[str, Any]:
    """Per topic: what the nodes say they sent, what the recorder holds, and the ratio.

    killed: nodes a fault killed. Their process reports nothing, so what they sent is
    unknown (a respawned process reports only its own part): no ratio for their topics.
    """
    from uav_msgs_py.topics import DIAGNOSTICS, all_topics, expected_sender

    sent: dict[str, int] = {}
    recorded: dict[str, int] = {}
    for rep in reports:
        if rep.get("role") == Role.RECORDER:
            recorded = dict(rep.get("recorded", {}))
        else:
            for t, n in (rep.get("sent") or {}).items():
                sent[t] = sent.get(t, 0) + int(n)
    topics = {t: {"sent": sent.get(t, 0), "recorded": recorded.get(t, 0)}
              for t in all_topics(scenario.n, mode == Mode.LOCKSTEP)}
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
