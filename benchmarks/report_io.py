"""What every benchmark does with its markdown table: print it, and write it to --out.

With `figures`, the key numbers also go to a JSON file next to it (same name, .json), which
benchmarks/summary.py reads to put every target next to its measured value in one table.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def publish(text: str, out: str | None, figures: dict[str, Any] | None = None) -> None:
    """Print the table; with an --out path, also write it there (benchmarks/results/*.md)."""
    print(text)
    if out:
        Path(out).write_text(text + "\n")
        if figures is not None:
            Path(out).with_suffix(".json").write_text(json.dumps(figures, indent=1, sort_keys=True) + "\n")
