"""What every benchmark does with its markdown table: print it, and write it to --out.

With `figures`, the key numbers also go to a JSON file next to it (same name, .json), which
benchmarks/summary.py reads to put every target next to its measured value in one table.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path
from typing import Any


def publish(text: str, out: str | None, figures: dict[str, Any] | None = None) -> None:
    """Print the table; with an --out path, also write it there (benchmarks/results/*.md)."""
    print(text)
    if out:
        Path(out).write_text(text + "\n")
        if figures is not None:
            Path(out).with_suffix(".json").write_text(json.dumps(figures, indent=1, sort_keys=True) + "\n")


def run_cli(cmd: list[str], timeout_s: float) -> tuple[dict[str, Any], dict[str, Any] | None, str]:
    """Run one `uav-formation ... --json` command: ({"exit", "wall_s"}, its record or None, the
    last line it wrote on stderr). A run over timeout_s gives exit None and no record."""
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return {"exit": None, "wall_s": time.perf_counter() - t0}, None, f"timed out after {timeout_s:g} s"
    out: dict[str, Any] = {"exit": r.returncode, "wall_s": time.perf_counter() - t0}
    lines = r.stdout.strip().splitlines()
    try:
        rec = json.loads(lines[-1]) if lines else None
    except json.JSONDecodeError:
        rec = None
    return out, rec if isinstance(rec, dict) else None, (r.stderr.strip().splitlines() or ["no record"])[-1]
