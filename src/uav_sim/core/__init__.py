"""The mission's ROS-free parts: vehicle, agents, wiring, local world, faults, health and the graph on paper."""
