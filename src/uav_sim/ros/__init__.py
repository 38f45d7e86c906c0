"""ROS 2 adapters: thin rclpy nodes around uav_sim.agents, the recorder, the worker and the orchestrator.

Only modules in this package (and uav_reference_ctrl.leader_node) import rclpy.
"""
