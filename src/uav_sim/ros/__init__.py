"""ROS 2 adapters, the only code that imports rclpy: nodes, transport, launch and introspection.

The nodes are thin: they take messages, call the ROS-free step functions of uav_sim.core and
publish what those return.
"""
