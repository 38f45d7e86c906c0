"""Type name -> rclpy message class, for the project's standard types."""

from __future__ import annotations

import importlib


def message_class(type_name: str) -> type:
    """'sensor_msgs/msg/JointState' -> sensor_msgs.msg.JointState."""
    pkg, sub, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{sub}"), name)
