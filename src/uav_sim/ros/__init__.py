"""ROS 2 adapters: thin rclpy nodes around uav_sim.core.agents, the recorder, the worker and the orchestrator.

Only modules in this package (and uav_sim.ros.nodes.leader_node) import rclpy.
"""
