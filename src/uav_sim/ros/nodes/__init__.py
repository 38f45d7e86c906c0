"""The rclpy nodes: thin adapters that call the agents' step functions."""
