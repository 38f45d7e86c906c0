"""The `uav-formation` command: argument parsing and printing; the work is done by uav_sim.app."""

from uav_sim.cli.commands import main

__all__ = ["main"]
