"""Fault table: the paper scenario's metrics under the faults `uav-formation run` injects, worst case first.

    python benchmarks/faults.py [--repeat 5] [--rows TEXT] [--set KEY=VALUE] [--out benchmarks/results/faults.md]
                                [--readme README.md]

Each row is a ROS 2 graph run (`uav-formation run --json`, its own free domain), scored from
its bag over the UAVs that flew to the end. A realtime row runs --repeat times (default 5); a
lockstep row once, since a lockstep mission is deterministic (reruns are bit-identical). For
each row the table gives the WORST J_total and the WORST min separation over its runs, how
many runs exited 0 and how many were healthy, the first unhealthy reason, and whether the
row meets the target: every run at or above the separation floor, exit 0 and healthy; or,
where a run cannot hold the floor, that run exits 1 with the reason. With --out, every run's
record goes to a JSON file next to the markdown (faults.json); with --readme, the worst-case
table also replaces the one between the README's markers. Packet loss needs root (network
namespaces + nftables): without it those rows say so.
"""

from __future__ import annotations

import argparse
import platform
import re
import sys
import tempfile
import time
from datetime import date
from pathlib import Path
from typing import Any

from report_io import publish, run_cli

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "config" / "paper.yaml"
CASES = [
    ("no fault", "lockstep", []),
    ("no fault", "realtime", []),
    ("uav_4 killed at 6 s", "lockstep", ["--fault", "kill:uav_4@6.0"]),
    ("uav_4 killed at 6 s", "realtime", ["--fault", "kill:uav_4@6.0"]),
    ("uav_1 (leader-linked) paused 1 s at 6 s", "lockstep", ["--fault", "pause:uav_1@6.0+1.0"]),
    ("uav_1 (leader-linked) paused 1 s at 6 s", "realtime", ["--fault", "pause:uav_1@6.0+1.0"]),
    ("uav_4 killed at 6 s, respawned", "lockstep", ["--fault", "kill:uav_4@6.0", "--respawn"]),
    ("uav_4 killed at 6 s, respawned", "realtime", ["--fault", "kill:uav_4@6.0", "--respawn"]),
    ("delay 20 ms (emulated on receipt)", "realtime", ["--delay", "20"]),
    ("delay 50 ms (emulated on receipt)", "realtime", ["--delay", "50"]),
    *[(f"loss {p} % (UAV/leader links)", mode, ["--loss", str(p)]) for p in (0, 10, 20, 40)
      for mode in ("lockstep", "realtime")],
]
COLUMNS = ("J_total", "recovery_time_s", "final_task_error_m", "min_separation_m", "accel_violation_s",
           "scored_uavs", "recorded_pct", "radio_dropped_pct", "rejoined_final_error_m")
KEPT = (*COLUMNS, "healthy", "health", "dropped", "killed", "rejoin_steps", "gaps")  # what a run's record keeps
BEGIN, END = "<!-- fault table: begin (benchmarks/faults.py writes it) -->", "<!-- fault table: end -->"
REASON_CHARS = 90  # the worst-case table's reason column is cut here (faults.json has it whole)


def run_case(mode: str, extra: list[str], sets: list[str], workdir: Path) -> dict[str, Any]:
    """One mission: its exit code, wall time and the fields of its record we keep (KEPT), or
    `error` (the last line on stderr) when it gave no record."""
    bag = workdir / f"bag_{time.monotonic_ns()}"
    overrides = [a for kv in sets for a in ("--set", kv)]
    out, rec, last_err = run_cli([sys.executable, "-m", "uav_sim.cli", "run", "--config", str(PAPER), "--mode", mode,
                                  "--bag", str(bag), "--json", *overrides, *extra], timeout_s=600)
    if rec is None or out["exit"] not in (0, 1):  # 1 with a record: an unhealthy run, still scored
        out["error"] = last_err
        return out
    # a respawned UAV's, or one that rejoined after a pause: its own error at the end (it has a gap,
    # so it is not in the formation metrics)
    rejoined = {**(rec.get("respawned") or {}), **(rec.get("rejoined_after_pause") or {})}
    if rejoined:
        rec["rejoined_final_error_m"] = max(v["final_task_error_m"] for v in rejoined.values())
        rec["rejoin_steps"] = [v["rejoin_step"] for v in rejoined.values()]
    out.update({k: rec[k] for k in KEPT if k in rec})
    return out


def _number(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def _separation_first(health: str) -> str:
    """A run's health reasons ('; '-joined) with those of the separation check first (the table cuts the rest)."""
    parts = health.split("; ")
    return "; ".join(sorted(parts, key=lambda r: "(separation floor)" not in r))


def worst_case(runs: list[dict[str, Any]], floor_m: float) -> dict[str, Any]:
    """The worst of a row's runs (records as run_case gives them): the largest J_total, the
    smallest min separation, how many exited 0 / were healthy / gave no record, the first
    unhealthy reason, and the target's verdict: "yes" when every run exited 0, healthy, at or
    above the floor; "exits 1" when every run that did not was refused loudly (exit 1 and a
    reason); "no" when a run broke the floor or was unhealthy yet exited 0, or gave no record."""
    scored = [r for r in runs if "error" not in r]
    js = [j for j in (_number(r.get("J_total")) for r in scored) if j is not None]
    seps = [s for s in (_number(r.get("min_separation_m")) for r in scored) if s is not None]
    reasons = [_separation_first(r.get("health") or r.get("error") or "?") for r in runs
               if "error" in r or r.get("exit") != 0 or r.get("healthy") is not True]

    def held(r: dict[str, Any]) -> bool:
        sep = _number(r.get("min_separation_m"))
        return r.get("exit") == 0 and r.get("healthy") is True and sep is not None and sep >= floor_m

    def loud(r: dict[str, Any]) -> bool:
        return "error" not in r and r.get("exit") == 1 and r.get("healthy") is False and bool(r.get("health"))

    if runs and all(held(r) for r in runs):
        verdict = "yes"
    elif runs and all(held(r) or loud(r) for r in runs):
        verdict = "exits 1"
    else:
        verdict = "no"
    return {"runs": len(runs), "exit_0": sum(r.get("exit") == 0 for r in runs),
            "healthy": sum(r.get("healthy") is True for r in runs), "failed": len(runs) - len(scored),
            "worst_J_total": max(js) if js else None, "worst_min_separation_m": min(seps) if seps else None,
            "below_floor": sum(s < floor_m for s in seps), "first_unhealthy": reasons[0] if reasons else "",
            "target": verdict}


def fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def _reason(text: str) -> str:
    text = re.sub(r"\s+", " ", text).replace("|", "/")
    return text if len(text) <= REASON_CHARS else text[:REASON_CHARS - 3] + "..."


def worst_table(rows: list[dict[str, Any]], floor_m: float) -> str:
    """The short worst-case table (markdown, between BEGIN and END): one line per row of the fault table."""
    target = {"yes": "yes", "exits 1": "exits 1 with the reason", "no": "**no**"}
    lines = [BEGIN, "", f"| fault | mode | runs | exit 0 | healthy | worst J_total | worst min separation (m) "
                        f"| target (>= {floor_m:g} m, exit 0, healthy) | first unhealthy reason |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        w = row["worst"]
        lines.append(f"| {row['fault']} | {row['mode']} | {w['runs']} | {w['exit_0']} | {w['healthy']} "
                     f"| {fmt(w['worst_J_total'])} | {fmt(w['worst_min_separation_m'])} | {target[w['target']]} "
                     f"| {_reason(w['first_unhealthy']) or '-'} |")
    return "\n".join([*lines, "", END])


def cell(values: list) -> str:
    """One value, or the range of several runs' values."""
    nums = [v for v in values if _number(v) is not None]
    if len(nums) > 1 and min(nums) != max(nums):
        return f"{fmt(min(nums))}-{fmt(max(nums))}"
    return fmt(values[-1] if values else None)


def _lost(runs: list[dict[str, Any]]) -> str:
    rec = runs[-1]
    dropped = rec.get("dropped") or {}
    return ", ".join([f"{n} at step {k} (clock)" for n, k in dropped.items()]
                     + [f"{n} (killed)" for n in rec.get("killed") or [] if n not in dropped]
                     + [f"rejoined at step {', '.join(map(str, sorted(r['rejoin_steps'])))}"
                        for r in runs if r.get("rejoin_steps")]) or "-"


def full_table(rows: list[dict[str, Any]]) -> list[str]:
    """Every metric column over each row's runs (the range where they differ)."""
    lines = ["| fault | mode | " + " | ".join(COLUMNS) + " | lost / rejoined | wall (s) |",
             "|---|---|" + "---|" * (len(COLUMNS) + 2)]
    for row in rows:
        runs = row["runs"]
        scored = [r for r in runs if "error" not in r]
        wall = sum(r["wall_s"] for r in runs) / len(runs)
        if not scored:
            lines.append(f"| {row['fault']} | {row['mode']} | failed: {_reason(runs[0]['error'])} |"
                         + " |" * (len(COLUMNS) + 1))
            continue
        cells = [cell([r.get(c, 6 if c == "scored_uavs" else None) for r in scored]) for c in COLUMNS]
        lost = _lost(scored)
        if len(scored) < len(runs):
            lost += f"; {len(runs) - len(scored)} run(s) failed: {_reason(runs[0].get('error', ''))}"
        lines.append(f"| {row['fault']} | {row['mode']} | " + " | ".join(cells) + f" | {lost} | {wall:.1f} |")
    return lines


def splice(text: str, block: str) -> str:
    """text with what lies between BEGIN and END (both included) replaced by block."""
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < i:
        raise ValueError(f"no fault table markers ({BEGIN} ... {END})")
    return text[:i] + block + text[j + len(END):]


def table_of(text: str) -> str:
    """The worst-case table (BEGIN to END) of a results file or of the README."""
    i, j = text.find(BEGIN), text.find(END)
    return text[i:j + len(END)] if 0 <= i < j else ""


def report(rows: list[dict[str, Any]], floor_m: float, command: str) -> str:
    """The whole results file: the worst-case table, then every column's range."""
    repeats = sorted({len(r["runs"]) for r in rows if r["mode"] == "realtime"})
    realtime = f"{'/'.join(map(str, repeats))} run(s) each" if repeats else "none"
    return "\n".join([
        f"# Fault table ({date.today().isoformat()})", "",
        f"Command: `{command}`; paper scenario (6 UAVs, 12 s), ref_pd; {platform.machine()}, "
        f"Python {platform.python_version()}. Metrics from each run's bag, over the UAVs that flew to the end. "
        f"Realtime rows: {realtime}; lockstep rows: one run each "
        "(deterministic: a rerun is bit-identical). Every run's record: faults.json.", "",
        "## Worst case", "",
        f"The largest J_total and the smallest min separation over a row's runs. Target: every run at or above "
        f"the {floor_m:g} m separation floor, exit 0 and healthy; where a run cannot hold it, that run exits 1 "
        "with the reason (the separation health check names the pair, the distance and the time).", "",
        worst_table(rows, floor_m), "",
        "## Every column", "", "Cells give the range over a row's runs.", "",
        *full_table(rows),
    ])


def _args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="results file (markdown; the run records go next to it, .json)")
    ap.add_argument("--readme", default=None, help="also put the worst-case table between this file's markers")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each realtime row (lockstep rows run once)")
    ap.add_argument("--rows", help="only the rows whose 'fault (mode)' contains one of these comma-separated texts")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scenario override passed to every run (e.g. duration=2 for a smoke run)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    from tqdm import tqdm

    from uav_sim.config.scenario import load_scenario

    floor_m = float(load_scenario(PAPER).scoring.separation_floor)
    wanted = [w.strip() for w in (args.rows or "").split(",") if w.strip()]
    cases = [c for c in CASES if not wanted or any(w in f"{c[0]} ({c[1]})" for w in wanted)]
    if not cases:
        print(f"faults.py: no row matches --rows {args.rows!r}", file=sys.stderr)
        return 2
    todo = [c for c in cases for _ in range(args.repeat if c[1] == "realtime" else 1)]
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, mode, extra in tqdm(todo, desc="fault runs", unit="run", file=sys.stderr):
            runs.setdefault((name, mode), []).append(run_case(mode, extra, args.set, Path(tmp)))
    rows = [{"fault": name, "mode": mode, "runs": rs, "worst": worst_case(rs, floor_m)}
            for (name, mode), rs in runs.items()]
    command = " ".join(["python benchmarks/faults.py", f"--repeat {args.repeat}",
                        *([f"--rows '{args.rows}'"] if args.rows else []), *(f"--set {kv}" for kv in args.set)])
    publish(report(rows, floor_m, command), args.out,
            {"date": date.today().isoformat(), "command": command, "floor_m": floor_m, "repeat": args.repeat,
             "rows": rows})
    if args.readme:
        readme = Path(args.readme)
        try:
            readme.write_text(splice(readme.read_text(), worst_table(rows, floor_m)))
        except (OSError, ValueError) as e:
            print(f"faults.py: --readme {args.readme}: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
