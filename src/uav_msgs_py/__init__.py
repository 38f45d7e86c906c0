"""Every topic name, QoS profile and message conversion of the graph, in one place.

Standard message types only (DESIGN.md section 3), so any ROS 2 tool reads them.
"""
