"""The formation stack around the algorithms: scenarios, vehicle model, engines, ROS graph, bags, scoring and the CLI.

Layers, each importing only those before it (an import-linter contract): config, core, engine,
records, analysis, tuning, ros, app, cli. uav_sim.ros holds the rclpy adapters.
"""

__version__ = "0.1.0"
