"""Every topic name, QoS profile and message conversion of the graph, in one place.

Standard message types only (DESIGN.md section 3), so any ROS 2 tool reads them. Only
convert imports the ROS message packages (it builds rclpy message objects, for the nodes);
the codecs (cdr, markers, validation, qos, topics, units, fields) have no ROS import, so the
bag readers and the analysis run without a ROS install.
"""
