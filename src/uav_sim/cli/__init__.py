"""The `uav-formation` command: parsing and printing only; the work is done by uav_sim.app.

Modules: parser (every command's flags, and the exit codes in its doc), entry (main: the
exit code of what went wrong), missions (run, compare), offline (check, score, tune, report,
bag, scenario), introspection (topic, node, graph), output (tables, JSON, warnings).
"""

from uav_sim.cli.entry import main
from uav_sim.cli.parser import build_parser

__all__ = ["build_parser", "main"]
