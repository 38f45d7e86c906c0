"""What every benchmark does with its markdown table: print it, and write it to --out."""

from __future__ import annotations

from pathlib import Path


def publish(text: str, out: str | None) -> None:
    """Print the table; with an --out path, also write it there (benchmarks/results/*.md)."""
    print(text)
    if out:
        Path(out).write_text(text + "\n")
