"""One table of every speed target of the project next to what `make bench` measured, with the machine.

    python benchmarks/summary.py [--results benchmarks/results] [--out FILE]

Reads the JSON figures scale.py and qp_solvers.py write next to their markdown tables
(report_io.publish) and says, per target, whether this machine met it. The detail of each
figure is in the section tables it links to.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
from datetime import date
from importlib import metadata
from pathlib import Path

from report_io import publish

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ros-jazzy-rclpy", "ros-fastrtps", "ros-rmw-fastrtps-cpp", "numpy", "numba", "osqp", "mcap", "rosbags")


def machine() -> str:
    """CPU model, cores, memory, OS and the versions that matter for these figures."""
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor() or platform.machine())
    mem_kb = next((int(line.split()[1]) for line in Path("/proc/meminfo").read_text().splitlines()
                   if line.startswith("MemTotal")), 0)
    os_name = next((line.split("=", 1)[1].strip('"') for line in Path("/etc/os-release").read_text().splitlines()
                    if line.startswith("PRETTY_NAME=")), platform.platform())
    versions = []
    for name in PACKAGES:
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions.append(f"{name} {metadata.version(name)}")
    return (f"{cpu}, {os.cpu_count()} cores, {mem_kb / 2**20:.0f} GiB, {os_name}, Python "
            f"{platform.python_version()}; {', '.join(versions)}")


def _get(doc: dict, *keys: str):
    for key in keys:
        if not isinstance(doc, dict) or key not in doc:
            return None
        doc = doc[key]
    return doc


def target_rows(scale: dict, qp: dict) -> list[str]:
    """(what, target, measured, met) for every target of the issue."""
    rows = []

    def row(what: str, target: str, value: float | str | None, fmt: str, ok) -> None:
        if isinstance(value, str):  # the run failed: why
            rows.append(f"| {what} | {target} | failed: {value} | **no** |")
            return
        shown = "not measured" if value is None else fmt.format(value)
        met = "-" if value is None else ("yes" if ok(value) else "**no**")
        rows.append(f"| {what} | {target} | {shown} | {met} |")

    def fig(*keys: str):
        """A figure, or the failure message of the run it comes from."""
        failed = _get(scale, *keys[:-1], "failed")
        return failed if failed else _get(scale, *keys)

    for per, label in (("1", "one process per UAV"), ("all", "every node in one process (the default)")):
        row(f"lockstep N = 6, {label}", ">= 10x real time", fig("lockstep", f"6/{per}", "rtf"),
            "{:.2f}x", lambda v: v >= 10)
        row(f"lockstep N = 6 per step / ping-pong floor, {label}", "<= 3x",
            fig("lockstep", f"6/{per}", "floor_ratio"), "{:.1f}x", lambda v: v <= 3)
    packed = [(k, v["rtf"]) for k, v in (scale.get("lockstep") or {}).items()
              if k.startswith("48/") and k != "48/1" and "rtf" in v]
    best = max(packed, key=lambda kv: kv[1]) if packed else None
    row(f"lockstep N = 48, nodes packed ({best[0].split('/')[1] if best else '-'} per process, the best)",
        ">= 1x real time", best[1] if best else None, "{:.2f}x", lambda v: v >= 1)
    for per in ("1", "all"):
        row(f"realtime 100 Hz N = 24, missed periods (events, {per} per process; median run)", "< 1 %",
            fig("realtime", f"24/events/{per}", "missed_pct"), "{:.1f} %", lambda v: v < 1)
    for executor, per in (("events", "1"), ("events", "all"), ("single", "1")):
        row(f"realtime 100 Hz N = 24, neighbour latency p99 ({executor}, {per} per process; median node)",
            "< 5 ms", fig("realtime", f"24/{executor}/{per}", "latency_p99_ms"), "{:.2f} ms", lambda v: v < 5)
    row("QP p99 per solve, default solver (OSQP)", "< 200 us", qp.get("osqp_p99_us"), "{:.0f} us",
        lambda v: v < 200)
    row("in-process engine N = 96", ">= 10x real time", _get(scale, "engine_rtf", "96"), "{:.0f}x",
        lambda v: v >= 10)
    for key, value in sorted((scale.get("recorder") or {}).items()):
        n, per = key.split("/")
        row(f"recorder at N = {n}, 100 Hz ({per} per process): recorded", "100 %",
            value.get("failed") or value.get("recorded_pct"), "{:.1f} %", lambda v: v >= 100.0)
    return rows


def cpu_bound_note(scale: dict, cores: int | None) -> list[str]:
    """What the CPU of the one-process-per-UAV lockstep run allows on this many cores: its
    processes' CPU a step, spread perfectly over the cores, is the shortest step it can take."""
    row = _get(scale, "lockstep", "6/1")
    if not row or "cpu_ms_per_step" not in row or not cores:
        return []
    cpu, dt_ms = row["cpu_ms_per_step"], row["ms_per_step"] * row["rtf"]
    least = cpu / cores
    return ["", f"One process per UAV is bound by CPU here: at lockstep N = 6 its processes used {cpu:.2f} ms of "
            f"CPU a step, so on {cores} cores a step takes at least {least:.2f} ms, at most {dt_ms / least:.1f}x "
            f"real time (measured {row['rtf']:.2f}x). 10x needs at most {cores * dt_ms / 10:.1f} ms of CPU a step "
            "([scale.md](scale.md), CPU ms per step)."]


def floor_rows(floor: dict) -> list[str]:
    """Lockstep all in one process against the in-process message floor (delivery_floor.py)."""
    steps = floor.get("steps") or {}
    if not steps:
        return []
    def intra(v: dict) -> str:
        return f"{v['intra_ms']:.2f}" if "intra_ms" in v else "not measured"
    return ["", "Lockstep with every node in one process and every message through Fast DDS (intra-process "
            "delivery off), against the least rclpy and Fast DDS charge for the step's messages with "
            "callbacks that do nothing; and the default, intra-process delivery, which that floor does not "
            "bound ([delivery_floor.md](delivery_floor.md), measured side by side in one run):", "",
            "| N | floor (ms a step) | via DDS (ms a step) | via DDS / floor | intra-process (ms a step) |",
            "|---|---|---|---|---|",
            *(f"| {n} | {v['floor_ms']:.2f} | {v['measured_ms']:.2f} | {v['measured_ms'] / v['floor_ms']:.1f}x "
              f"| {intra(v)} |" for n, v in sorted(steps.items(), key=lambda kv: int(kv[0])))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(ROOT / "benchmarks" / "results"))
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    res = Path(args.results)
    scale = json.loads((res / "scale.json").read_text()) if (res / "scale.json").exists() else {}
    qp = json.loads((res / "qp_solvers.json").read_text()) if (res / "qp_solvers.json").exists() else {}
    floor = json.loads((res / "delivery_floor.json").read_text()) if (res / "delivery_floor.json").exists() else {}
    lines = [f"# Benchmarks ({date.today().isoformat()})", "", f"Machine: {machine()}.", "",
             "Made by `make bench` (40-65 min on 2 cores). The project's speed targets; the figures come from "
             "[scale.md](scale.md) (engine, lockstep graph, realtime, recorder; ping-pong floor "
             f"{scale.get('pingpong_floor_us', float('nan')):.0f} us per round trip in the same run) and "
             "[qp_solvers.md](qp_solvers.md); [engine_speed.md](engine_speed.md) and "
             "[graph_speed.md](graph_speed.md) have the per-variant and per-node detail.", "",
             "| figure | target | measured | met |", "|---|---|---|---|", *target_rows(scale, qp),
             *cpu_bound_note(scale, os.cpu_count()), *floor_rows(floor)]
    publish("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
