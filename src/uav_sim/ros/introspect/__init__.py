"""Inspecting a live mission: topics, nodes, echo, hz and the graph against its plan (ros2-CLI-like)."""
