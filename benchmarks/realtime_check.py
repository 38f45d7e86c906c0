"""The realtime rows of benchmarks/scale.py alone: 100 Hz, EventsExecutor, five runs each.

    python benchmarks/realtime_check.py [--repeat 5] [--out FILE]

N = 6 with one process per UAV and with every node in one process, N = 24 with every
node in one process: the rows whose missed-period figures a change must keep. A quick
check (about five minutes) beside the 40-minute `make bench`.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
from datetime import date
from pathlib import Path

import scale
from report_io import publish


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out")
    args = ap.parse_args(argv)
    scale.EXECUTORS = ("events",)
    with tempfile.TemporaryDirectory() as tmp:
        rows = scale.realtime_rows([6], [1, "all"], Path(tmp), args.repeat)
        rows += scale.realtime_rows([24], ["all"], Path(tmp), args.repeat)[2:]  # its header once
    text = "\n".join([f"# Realtime 100 Hz, default executor ({date.today()})", "",
                      f"`python benchmarks/realtime_check.py --repeat {args.repeat}`; {platform.machine()}, "
                      f"Python {platform.python_version()}.", "", *rows])
    publish(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
