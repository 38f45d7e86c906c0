"""The formation stack around the algorithms: scenarios, vehicle model, engines, ROS graph, bags, scoring and the CLI.

Layers (each imports only those before it): config, core, engine, records, analysis, tuning, app, cli;
uav_sim.ros holds the rclpy adapters.
"""

__version__ = "0.1.0"
