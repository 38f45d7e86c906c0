"""A study's results on disk: the run cache (runs.jsonl) and the tidy table (runs.parquet, runs.csv).

runs.jsonl gets one JSON line per run as soon as the run is back, flushed, so a sweep that is
killed loses only the runs in flight; a line cut short by the kill is skipped when read. It is
what a resumed sweep skips (by run id) and what the table is rebuilt from, in the spec's order.
Where there is no cache but a table (a folder copied without it), the table's rows seed a new
cache. To run some runs again, delete their lines from runs.jsonl.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd

from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.study.runs import OUTCOME_COLUMNS

CACHE, PARQUET, CSV = "runs.jsonl", "runs.parquet", "runs.csv"
LEADING = ("run_id", "scenario", "variant", "seed", "draw_index", "n_uavs")
INTEGER_COLUMNS = ("seed", "draw_index", "n_uavs")


def _cell(v: Any) -> Any:
    """A cell of a table read back as JSON keeps it: numpy scalars as Python's, missing as None."""
    if v is None or v is pd.NA:
        return None
    return v.item() if isinstance(v, np.generic) else v


def read_cache(folder: Path) -> dict[str, dict[str, Any]]:
    """run id -> row of every complete line of runs.jsonl (the last line of an id wins)."""
    path = folder / CACHE
    rows: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return rows
    with path.open(encoding="utf-8") as f:
        for line in f:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:  # cut short by a kill: that run is simply not done
                continue
            if isinstance(row, dict) and isinstance(row.get("run_id"), str):
                rows[row["run_id"]] = row
    return rows


def seed_cache(folder: Path) -> int:
    """No runs.jsonl but a runs.parquet: write the table's rows as the cache; how many."""
    if (folder / CACHE).exists() or not (folder / PARQUET).is_file():
        return 0
    table = pd.read_parquet(folder / PARQUET)
    with (folder / CACHE).open("w", encoding="utf-8") as f:
        for rec in table.to_dict("records"):
            append(f, {k: _cell(v) for k, v in rec.items()})
    return len(table)


def open_cache(folder: Path) -> IO[str]:
    """runs.jsonl for appending, a last line cut short by a kill removed first (else the next row would
    be glued to it and lost too)."""
    path = folder / CACHE
    if path.is_file() and path.stat().st_size:
        with path.open("rb+") as f:
            data = f.read()
            if not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)
    return path.open("a", encoding="utf-8")


def append(f: IO[str], row: dict[str, Any]) -> None:
    """One row as one line, flushed at once."""
    f.write(json.dumps(row) + "\n")
    f.flush()


def columns(rows: Sequence[dict[str, Any]], params: Sequence[str]) -> list[str]:
    """The table's columns: run facts, the parameters, every metric, the outcome."""
    present = {k for r in rows for k in r}
    lead = [c for c in LEADING if c in present]
    return lead + [p for p in params if p not in lead] + list(METRIC_KEYS) + list(OUTCOME_COLUMNS)


def build_table(rows: Sequence[dict[str, Any]], params: Sequence[str]) -> pd.DataFrame:
    """The tidy table: one row a run, one column a parameter, metric or outcome; types kept."""
    cols = columns(rows, params)
    table = pd.DataFrame([{c: r.get(c) for c in cols} for r in rows], columns=cols)
    for c in cols:
        values = [v for v in table[c] if v is not None and not (isinstance(v, float) and math.isnan(v))]
        if not values:
            continue
        if all(isinstance(v, bool) for v in values):
            table[c] = table[c].astype("boolean")
        elif c in INTEGER_COLUMNS or all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            table[c] = table[c].astype("Int64")
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            table[c] = table[c].astype("float64")
        elif not all(isinstance(v, str) for v in values):  # mixed kinds: one text column
            table[c] = [None if v is None else json.dumps(v) if not isinstance(v, str) else v for v in table[c]]
    return table


def write_table(table: pd.DataFrame, folder: Path) -> list[Path]:
    """runs.parquet and runs.csv, each written next to itself first and then moved into place."""
    out = []
    for name, write in ((PARQUET, lambda p: table.to_parquet(p, index=False)),
                        (CSV, lambda p: table.to_csv(p, index=False))):
        tmp = folder / f".{name}.tmp"
        write(tmp)
        tmp.replace(folder / name)
        out.append(folder / name)
    return out
