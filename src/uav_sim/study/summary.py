"""study.md: what a sweep ran, how many runs of each outcome, which failed and why, and where the files are."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import pandas as pd

from uav_sim.study.plan import column_value
from uav_sim.study.spec import Spec
from uav_sim.study.table import CACHE, CSV, PARQUET

MAX_FAILURES = 20  # failed runs listed in study.md (the table has them all)


def _what(spec: Spec) -> str:
    """One line on the study's scenarios."""
    if spec.source == "base":
        return f"the scenario file `{spec.scenario}`"
    if spec.source == "generate":
        g = spec.scenario
        return (f"generated scenarios ({g['n']} UAVs, {g['shape']}, spacing {g['spacing']:g} m, graph {g['graph']}, "
                f"{g['vehicle']}), one a seed")
    d = spec.scenario
    return (f"drawn scenarios (uav_sim.config.draws: {d['count']} a seed, {d['sizes'][0]}-{d['sizes'][1]} UAVs, "
            f"demand {d['demand'][0]:g}-{d['demand'][1]:g})")


def _swept(spec: Spec) -> list[str]:
    if spec.grid:
        return [f"- `{k}` (grid): {', '.join(str(column_value(v)) for v in vs)}" for k, vs in spec.grid.items()]
    if spec.sample:
        count, seed, ranges = spec.sample
        lines = [f"- sample of {count} points (seed {seed}):"]
        for k, r in ranges.items():
            how = f"one of {', '.join(map(str, r.choices))}" if r.choices else \
                f"{r.low:g} .. {r.high:g}{', log scale' if r.log else ''}{', integers' if r.integer else ''}"
            lines.append(f"  - `{k}`: {how}")
        return lines
    return ["- nothing swept: the variants (and seeds) only"]


def _failures(table: pd.DataFrame, params: Sequence[str]) -> list[str]:
    bad = table[table["status"] != "ok"]
    if bad.empty:
        return ["None: every run is healthy."]
    head = ["run_id", "variant", *params, "status", "reason"]
    lines = [f"{len(bad)} run(s) not ok; the first {min(len(bad), MAX_FAILURES)}:", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in bad.head(MAX_FAILURES).iterrows():
        reason = r["error"] if isinstance(r["error"], str) else r["health"]
        cells = [r["run_id"], r["variant"], *[r[p] for p in params], r["status"], str(reason).replace("|", "/")]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return lines


def write_summary(spec: Spec, table: pd.DataFrame, params: Sequence[str], facts: dict[str, Any],
                  figures: Sequence[Path], folder: Path) -> Path:
    """folder/study.md; facts: executed, reused, wall_s, where, command."""
    counts = table["status"].value_counts()
    n_ok, n_unhealthy = int(counts.get("ok", 0)), int(counts.get("unhealthy", 0))
    n_error, n_lost = int(counts.get("error", 0)), int(counts.get("lost", 0))
    rate = f" ({facts['executed'] / facts['wall_s']:.2f} runs/s)" if facts["executed"] and facts["wall_s"] else ""
    seeds = ", ".join(map(str, spec.seeds)) if spec.seeds else "none (a scenario file has nothing random)"
    lines = [
        f"# Study: {spec.name}", "",
        f"Spec `{spec.path}`: {_what(spec)}; variants {', '.join(spec.variants)}; seeds {seeds}.  ",
        f"Made by `{facts['command']}` on {datetime.now(timezone.utc).isoformat(timespec='seconds')}.", "",
        "Swept:", "", *_swept(spec), "",
        "Fixed overrides (`set`): " + (", ".join(f"`{k}={column_value(v)}`" for k, v in spec.fixed.items())
                                       or "none") + ".", "",
        "| runs | count |", "|---|---|", f"| in the spec | {len(table)} |",
        f"| run now ({facts['where']}) | {facts['executed']} |", f"| from the cache | {facts['reused']} |",
        f"| ok (healthy) | {n_ok} |", f"| unhealthy | {n_unhealthy} |", f"| error (the run raised) | {n_error} |",
        f"| lost (a worker failed; run again by the next sweep) | {n_lost} |", "",
        f"Wall time: {facts['wall_s']:.1f} s for the {facts['executed']} runs run now{rate}.", "",
        "## Runs not ok", "", *_failures(table, params), "",
        "## Files", "",
        f"- [{PARQUET}]({PARQUET}) and [{CSV}]({CSV}): one row a run (run id, parameters, variant, seed, "
        f"every metric, health, status, wall time)",
        f"- [{CACHE}]({CACHE}): the cache a resumed sweep skips; delete a run's line to run it again",
        *[f"- [figures/{p.name}](figures/{p.name})" for p in figures], "",
        "## The spec", "", "```yaml", spec.text.rstrip(), "```",
    ]
    path = folder / "study.md"
    path.write_text("\n".join(lines) + "\n")
    return path
