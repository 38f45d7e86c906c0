"""Warnings from a node's hot path without rclpy's caller lookup.

rclpy's `RcutilsLogger.log` finds its caller with `inspect.getframeinfo` on every call, which
walks `sys.modules` (a realpath per module not seen before) and reads source lines. In a UAV
process the first warning of a mission ("nothing from uav_6 for 50 steps") took about 0.5 s
(py-spy, one process per node on two cores): long enough for its neighbours to leave it out as
silent too, whose own first warnings then froze them in turn. `warn` hands the message to the
same rcutils function `RcutilsLogger.log` ends in (console, log file and /rosout alike), with the
caller given instead of looked up; it has no `once` / `throttle` filters, which no node uses.
"""

from __future__ import annotations

from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import LoggingSeverity

__all__ = ["warn"]


def warn(logger: Any, message: str, function: str = "warn", file: str = __file__, line: int = 0) -> bool:
    """Log `message` at WARN on `logger` (an rclpy logger); False when that level is off."""
    if not logger.is_enabled_for(LoggingSeverity.WARN):
        return False
    _rclpy.rclpy_logging_rcutils_log(LoggingSeverity.WARN, logger.name, message, function, file, line)
    return True
