"""The Table-2-style markdown comparison, shared by `compare` and `report`."""

from __future__ import annotations

import math
from typing import Any

from uav_sim.analysis.metrics import PAPER_TABLE2

COLUMNS = ("whole_time_s", "recovery_time_s", "max_interval_error_m", "min_separation_m", "J_total",
           "rms_error_m", "accel_violation_s", "qp_infeasible_steps", "healthy")
PAPER_COLUMNS = (("whole_time_s", "paper whole (s)"), ("recovery_time_s", "paper recovery (s)"),
                 ("max_interval_m", "paper max interval (m)"))


def fmt(v: Any) -> str:
    """Compact human form of a metric value."""
    if v is None:
        return "-"
    if isinstance(v, bool) or type(v).__name__ == "bool_":
        return "yes" if v else "no"
    if isinstance(v, int) or type(v).__name__.startswith("int"):
        return str(int(v))
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, float) or type(v).__name__.startswith("float"):
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.3e}"
    return str(v)


def comparison_markdown(rows: list[tuple[str, dict[str, Any]]]) -> str:
    """rows: (variant, metrics and healthy); the paper's numbers go in their own columns."""
    head = ["variant", *COLUMNS, *(title for _, title in PAPER_COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for variant, m in rows:
        paper = PAPER_TABLE2.get(variant, {})
        cells = [variant]
        for k in COLUMNS:
            cell = fmt(m.get(k))
            if k == "whole_time_s" and not m.get("whole_time_settled", True):
                cell += " (not settled)"
            if k == "recovery_time_s" and not m.get("recovery_settled", True):
                cell += " (not settled)"
            cells.append(cell)
        cells += [fmt(paper.get(k)) for k, _ in PAPER_COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
