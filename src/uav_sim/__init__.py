"""Quadrotor model, scenarios, in-process engine, scoring and the `uav-formation` CLI."""

__version__ = "0.1.0"
