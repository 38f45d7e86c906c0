"""`uav-formation` itself: parse, run the command, and turn what went wrong into an exit code."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from uav_sim.cli.output import EXIT_BAD_INPUT
from uav_sim.cli.parser import build_parser
from uav_sim.config.scenario import ConfigError

EXIT_INTERRUPTED = 130


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command line (sys.argv[1:] by default); its exit code (uav_sim.cli.parser's doc)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # what a tuned file says made it
    if getattr(args, "allow_unstable", False):  # a scenario key: nodes and bags carry it
        args.set.append("consensus.allow_unstable=true")
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"uav-formation: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("uav-formation: interrupted; processes stopped, the bag was closed", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `uav-formation topic echo ... | head`: the reader left, not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # a path that cannot be read or written: the user's to fix, in one line
        where = f": {exc.filename}" if exc.filename else ""
        print(f"uav-formation: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        from uav_sim.ros.launch.orchestrator import MissionError

        if isinstance(exc, MissionError):
            print(f"uav-formation: mission failed: {exc}", file=sys.stderr)
            return 1
        raise
