"""The parameters every mission node reads: the resolved scenario file and the time mode."""

from __future__ import annotations

from rclpy.node import Node

from uav_sim.config.scenario import Scenario, load_scenario


def mission_parameters(node: Node) -> tuple[Scenario, str, str]:
    """Declare and read `scenario_file` and `mode`; returns (scenario, mode, scenario_file)."""
    node.declare_parameter("scenario_file", "")
    node.declare_parameter("mode", "lockstep")
    path = node.get_parameter("scenario_file").value
    return load_scenario(path), node.get_parameter("mode").value, path


def rejoin_schedule(node: Node) -> dict[str, int]:
    """Declare and read `rejoins` ("uav_4:700", ...): killed nodes that a respawn brings back,
    and the step each publishes again (lockstep: everyone takes it back at that step)."""
    node.declare_parameter("rejoins", [""])
    out = {}
    for item in node.get_parameter("rejoins").value:
        if item:
            name, _, step = item.partition(":")
            out[name] = int(step)
    return out
