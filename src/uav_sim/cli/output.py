"""What the CLI prints: records as a table or JSON, and one warning line per unhealthy run."""

from __future__ import annotations

import json
import sys
from typing import Any

from uav_sim.app.record import json_value

EXIT_UNHEALTHY = 1
EXIT_BAD_INPUT = 2


def print_record(record: dict[str, Any], as_json: bool) -> None:
    """One record: a JSON object on one line (non-finite numbers as null), or a key/value table."""
    if as_json:
        print(json.dumps({k: json_value(v) for k, v in record.items()}))
    else:
        print_table(record)


def print_table(record: dict[str, Any]) -> None:
    from uav_sim.analysis.tables import fmt

    width = max(len(k) for k in record)
    for k, v in record.items():
        print(f"{k:<{width}}  {fmt(v)}")


def warn_unhealthy(records: list[dict[str, Any]]) -> int:
    """One warning line on stderr for each unhealthy record; EXIT_UNHEALTHY if there was one, else 0."""
    bad = [r for r in records if r.get("healthy") is False]
    for r in bad:
        print(f"uav-formation: warning: unhealthy run ({r.get('variant') or r.get('bag')}): {r.get('health')}",
              file=sys.stderr)
    return EXIT_UNHEALTHY if bad else 0


def note(message: str) -> None:
    """One note line on stderr (what an option does on this machine)."""
    print(f"uav-formation: note: {message}", file=sys.stderr)
