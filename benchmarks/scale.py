"""How the stack scales with the number of UAVs: engine, lockstep and realtime graph, recorder.

    python benchmarks/scale.py [--engine-n 6 24 96] [--graph-n 6 12 24 48] [--packs 1 8 all all-dds]
        [--realtime-n 6 24] [--realtime-packs 1 all all-dds] [--recorder-n 48] [--out FILE]

Formations of N > 6 come from `uav-formation scenario new --shape grid --graph random`
(the random graph keeps the discrete consensus stable; trees and rings of 12 and more
UAVs are not, see FormationGraph.ren_spectral_radius); N = 6 is the paper scenario. The
engine rows give the median stepping time of `--repeat` runs; the lockstep rows the
clock's first-to-last /clock, next to the DDS floor measured in the same run (a bare
rclpy ping-pong between two processes, benchmarks/pingpong.py): a lockstep step is at
least one round trip. "all" packs every node of the mission into one process, where the
nodes hand their messages to each other directly (uav_sim.ros.transport.intra_process); "all-dds" is
the same layout with that off, so every message goes through Fast DDS's in-process
delivery. Realtime rows run 100 Hz on the wall clock with both executors; the recorder
rows count what it holds of a realtime mission. Figures for summary.py go to the JSON
file next to --out.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import yaml

from report_io import publish

ROOT = Path(__file__).resolve().parents[1]


def scenario_file(n: int, folder: Path) -> Path:
    if n == 6:
        return ROOT / "config" / "paper.yaml"
    from uav_sim.config.generate import new_scenario

    path = folder / f"grid{n}.yaml"
    path.write_text(yaml.safe_dump(new_scenario(n, "grid", 0.8, "random", seed=0)))
    return path


FIGURES: dict = {"engine_rtf": {}, "lockstep": {}, "realtime": {}, "recorder": {}}  # for summary.py
EXECUTORS = ("events", "single")  # rclpy executors of the realtime rows


def engine_rows(ns: list[int], repeat: int, folder: Path) -> list[str]:
    from uav_sim.config.variants import load_variant
    from uav_sim.engine.inproc import run

    rows = ["| N | steps | median wall (ms) | real-time factor |", "|---|---|---|---|"]
    for n in ns:
        s, _ = load_variant(scenario_file(n, folder), "ref_pd")
        run(s, "ref_pd")  # warm-up: numba cache, OSQP
        walls = [run(s, "ref_pd").wall_s for _ in range(repeat)]
        med = statistics.median(walls)
        rows.append(f"| {n} | {s.steps} | {med * 1e3:.0f} | {s.duration / med:.0f}x |")
        FIGURES["engine_rtf"][str(n)] = s.duration / med
    return rows


def process_cpu_s(reports: list[dict]) -> float:
    """CPU seconds of every worker process during the mission (each node reports its process's),
    and of the recorder's bag writer process (uav_sim.records.bag_process, until the bag was finished)."""
    return sum((r.get("mission_cpu_s") or 0.0) / max(1, r.get("process_nodes", 1)) + writer_cpu_s([r])
               for r in reports)


def writer_cpu_s(reports: list[dict]) -> float:
    """CPU seconds of the recorders' bag writer processes."""
    return sum(r.get("bag_writer_cpu_s") or 0.0 for r in reports if r.get("role") == "recorder")


ALL_DDS = "all-dds"  # every node in one process, with intra-process delivery off (every message via Fast DDS)


def _layout(per) -> tuple:
    """(nodes_per_process, intra_process) of a --packs value."""
    return ("all", "off") if per == ALL_DDS else (per, "on")


def _run(s, mode: str, per, executor: str = "events") -> dict:
    from uav_sim.config.options import MissionOptions
    from uav_sim.ros.launch.orchestrator import run_mission

    per, intra = _layout(per)
    with tempfile.TemporaryDirectory() as tmp:
        return run_mission(s, MissionOptions(s.source, mode=mode, bag=Path(tmp) / "bag", nodes_per_process=per,
                                             executor=executor, intra_process=intra == "on"))


def graph_rows(ns: list[int], packs: list, folder: Path, floor_s: float, repeat: int = 1) -> list[str]:
    """Lockstep rows; each configuration `repeat` times, the median run shown (a failed run ends
    its configuration)."""
    from uav_sim.config.variants import load_variant
    from uav_sim.ros.launch.orchestrator import node_groups

    rows = ["| N | UAV nodes per process | processes | runs | stepping (s, median run; range) | real-time factor "
            "| ms per step | per step / ping-pong floor | CPU ms per step (all processes) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for n in ns:
        s, _ = load_variant(scenario_file(n, folder), "ref_pd")
        for per in packs:
            if per not in ("all", ALL_DDS) and per > n:
                continue
            n_proc = len(node_groups(s, "lockstep", _layout(per)[0]))
            runs = []
            try:
                for _ in range(repeat):
                    out = _run(s, "lockstep", per)
                    runs.append((out["timing"]["stepping_wall_s"], process_cpu_s(out["reports"]) / s.steps))
            except Exception as exc:  # a row that cannot run says why, the others go on
                rows.append(f"| {n} | {per} | {n_proc} | {len(runs)} of {repeat} | failed: {str(exc)[:80]} "
                            "| | | | |")
                FIGURES["lockstep"][f"{n}/{per}"] = {"failed": str(exc)[:80]}
                continue
            runs.sort()
            step_s, cpu = runs[(len(runs) - 1) // 2]  # the median run (the lower one of an even count)
            per_step = step_s / s.steps
            rows.append(f"| {n} | {per} | {n_proc} | {len(runs)} | {step_s:.2f} ({runs[0][0]:.2f}-{runs[-1][0]:.2f}) "
                        f"| {s.duration / step_s:.2f}x | {per_step * 1e3:.2f} | {per_step / floor_s:.1f}x "
                        f"| {cpu * 1e3:.2f} |")
            FIGURES["lockstep"][f"{n}/{per}"] = {"rtf": s.duration / step_s, "ms_per_step": per_step * 1e3,
                                                 "floor_ratio": per_step / floor_s, "cpu_ms_per_step": cpu * 1e3}
    return rows


def realtime_rows(ns: list[int], packs: list, folder: Path, repeat: int) -> list[str]:
    """100 Hz on the wall clock: timer periods, missed periods, latency, CPU and memory per
    node; each configuration `repeat` times (missed periods vary from run to run)."""
    from uav_sim.config.variants import load_variant

    rows = ["| N | executor | UAV nodes per process | runs | missed periods (median run; range) "
            "| period p99 (ms, median / worst node) | latency p50 / p99 (ms, median node; worst node's p99) "
            "| message age min / p50 / p99 (ms: arrival - the step's due time t0 + k dt) "
            "| CPU per UAV node (cores) | bag writer process CPU (cores) | RSS per process (MB) | recorded |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in ns:
        s, _ = load_variant(scenario_file(n, folder), "ref_pd")
        for executor in EXECUTORS:
            for per in packs:
                runs, failed = [], None
                for _ in range(repeat):
                    try:
                        runs.append(_realtime_figures(_run(s, "realtime", per, executor), s))
                    except Exception as exc:
                        failed = str(exc)[:90]
                key = f"{n}/{executor}/{per}"
                if not runs:
                    rows.append(f"| {n} | {executor} | {per} | 0 of {repeat} | failed: {failed} | | | | | | | |")
                    FIGURES["realtime"][key] = {"failed": failed}
                    continue
                runs.sort(key=lambda r: r["missed_pct"])
                med = runs[(len(runs) - 1) // 2]  # the median run (the lower one of an even count)
                FIGURES["realtime"][key] = {
                    "missed_pct": med["missed_pct"],
                    "missed_pct_range": [runs[0]["missed_pct"], runs[-1]["missed_pct"]],
                    "period_p99_ms": med["period_worst"], "latency_p99_ms": med["lat"]["p99"],
                    "latency_p99_ms_worst_node": med["lat_worst"], "age_p99_ms": med["age"]["p99"],
                    "recorded_pct": min(r["recorded"] for r in runs), "runs": len(runs)}
                runs_s = f"{len(runs)}" + (f" of {repeat} ({failed})" if failed else "")
                rows.append(
                    f"| {n} | {executor} | {per} | {runs_s} | {med['missed']} of {med['planned']} "
                    f"({med['missed_pct']:.1f} %; {runs[0]['missed_pct']:.1f}-{runs[-1]['missed_pct']:.1f} %) "
                    f"| {med['period_med']:.1f} / {med['period_worst']:.1f} "
                    f"| {med['lat']['p50']:.2f} / {med['lat']['p99']:.2f} ({med['lat_worst']:.2f}) "
                    f"| {med['age_min']:.2f} / {med['age']['p50']:.2f} / {med['age']['p99']:.2f} "
                    f"| {med['cpu']:.3f} | {med['writer_cpu']:.2f} | {med['rss']:.0f} "
                    f"| {min(r['recorded'] for r in runs):.1f} % |")
    return rows


def _realtime_figures(out: dict, s) -> dict:
    """One realtime run's figures; per-node statistics are summarised by the median node."""
    from uav_sim.analysis.latency import missed_periods

    reps = [r for r in out["reports"] if r.get("role") in ("uav", "leader")]
    missed, planned = missed_periods(out["reports"], s.steps)
    p99 = [r["period_ms"]["p99"] for r in reps if r.get("period_ms")]
    lat = [r["latency_ms"] for r in reps if r.get("latency_ms")]
    ages = [r["message_age_ms"] for r in reps if r.get("message_age_ms")]
    wall = out["timing"]["mission_wall_s"]
    return {"missed": missed, "planned": planned, "missed_pct": 100 * missed / planned,
            "period_med": statistics.median(p99), "period_worst": max(p99),
            "lat": {q: statistics.median(x[q] for x in lat) for q in ("p50", "p99")},
            "lat_worst": max(x["p99"] for x in lat),
            "age": {q: statistics.median(x[q] for x in ages) for q in ("p50", "p99")},
            "age_min": min(x["min"] for x in ages),
            "cpu": statistics.median((r.get("mission_cpu_s") or 0) / max(1, r.get("process_nodes", 1)) / wall
                                     for r in reps if r.get("role") == "uav"),
            "writer_cpu": writer_cpu_s(out["reports"]) / wall,
            "rss": statistics.median(r.get("process_max_rss_mb", float("nan")) for r in out["reports"]),
            "recorded": recorded(out, s)}


def recorded(out: dict, s) -> float:
    """Percentage of the planned messages the recorder holds (the run's own delivery count)."""
    from uav_sim.app.graph import recorded_vs_sent

    return recorded_vs_sent(out["reports"], s, out.get("mode", "realtime"))["total_pct"]


def recorder_rows(n: int, packs: list, folder: Path) -> list[str]:
    """Messages per second the recorder takes in a 100 Hz realtime mission of n UAVs."""
    from uav_sim.config.variants import load_variant

    s, _ = load_variant(scenario_file(n, folder), "ref_pd")
    rows = ["| N | UAV nodes per process | messages recorded | mission wall (s) | messages per second | recorded |",
            "|---|---|---|---|---|---|"]
    for per in packs:
        try:
            out = _run(s, "realtime", per)
        except Exception as exc:
            rows.append(f"| {n} | {per} | failed: {str(exc)[:100]} | | | |")
            FIGURES["recorder"][f"{n}/{per}"] = {"failed": str(exc)[:100]}
            continue
        rec = next(r for r in out["reports"] if r.get("role") == "recorder")
        total = sum(rec["recorded"].values())
        wall = out["timing"]["mission_wall_s"]
        rows.append(f"| {n} | {per} | {total:,} | {wall:.1f} | {total / wall:,.0f} | {recorded(out, s):.1f} % |")
        FIGURES["recorder"][f"{n}/{per}"] = {"msgs_per_s": total / wall, "recorded_pct": recorded(out, s)}
    return rows


def _pack(value: str):
    return value if value in ("all", ALL_DDS) else int(value)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine-n", type=int, nargs="+", default=[6, 24, 96])
    ap.add_argument("--graph-n", type=int, nargs="+", default=[6, 12, 24, 48])
    ap.add_argument("--packs", type=_pack, nargs="+", default=[1, 8, "all", ALL_DDS],
                    help="UAV nodes per process to compare (all: every node in one process; all-dds: the same "
                         "with intra-process delivery off)")
    ap.add_argument("--graph-repeat", type=int, default=3, help="runs of each lockstep configuration")
    ap.add_argument("--realtime-n", type=int, nargs="+", default=[6, 24])
    ap.add_argument("--realtime-packs", type=_pack, nargs="+", default=[1, "all", ALL_DDS])
    ap.add_argument("--realtime-repeat", type=int, default=3, help="runs of each realtime configuration")
    ap.add_argument("--recorder-n", type=int, default=48)
    ap.add_argument("--recorder-packs", type=_pack, nargs="+", default=[8, "all"])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from pingpong import round_trips

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        floor = statistics.median(round_trips(2000, "events"))
        FIGURES["pingpong_floor_us"] = floor * 1e6
        engine = engine_rows(args.engine_n, args.repeat, folder)
        graph = graph_rows(args.graph_n, args.packs, folder, floor, args.graph_repeat)
        realtime = realtime_rows(args.realtime_n, args.realtime_packs, folder, args.realtime_repeat)
        recorder = recorder_rows(args.recorder_n, args.recorder_packs, folder)
    lines = [f"# Scale ({date.today().isoformat()})", "",
             f"Command: `python benchmarks/scale.py`; {platform.machine()}, Python {platform.python_version()}, "
             f"{time.perf_counter() - t0:.0f} s. N > 6: `scenario new --n N --shape grid --graph random --seed 0`.",
             "", "## In-process engine (ref_pd)", "", *engine, "",
             f"## Lockstep ROS 2 graph (EventsExecutor); ping-pong floor {floor * 1e6:.0f} us per round trip "
             f"(median of 2,000, same run)", "", *graph, "",
             "## Realtime 100 Hz (latency: a node's publish call to the receiver's callback, any executor)", "",
             *realtime, "", "## Recorder, realtime 100 Hz", "", *recorder]
    publish("\n".join(lines), args.out, FIGURES)
    return 0


if __name__ == "__main__":
    sys.exit(main())
