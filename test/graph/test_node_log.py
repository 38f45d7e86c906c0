"""A node's warnings reach the console without rclpy's caller lookup (uav_sim.ros.nodes.node_log)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

from conftest import domain_env

CHILD = textwrap.dedent("""
    import inspect
    import rclpy
    from rclpy.logging import LoggingSeverity
    from uav_sim.ros.nodes import node_log

    def no_lookup(*args, **kwargs):
        raise AssertionError("inspect.getframeinfo called: the slow caller lookup")

    rclpy.init()
    node = rclpy.create_node("uav_9")
    inspect.getframeinfo = no_lookup
    assert node_log.warn(node.get_logger(), "nothing from uav_8 for 50 steps")
    node.get_logger().set_level(LoggingSeverity.ERROR)
    assert not node_log.warn(node.get_logger(), "not shown")
    print("done", flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")


def test_a_warning_is_logged_with_no_caller_lookup(ros_domain):
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60,
                       env=domain_env(ros_domain))
    assert r.returncode == 0 and "done" in r.stdout, r.stderr[-800:]
    assert "[WARN]" in r.stderr and "[uav_9]: nothing from uav_8 for 50 steps" in r.stderr, r.stderr[-800:]
    assert "not shown" not in r.stderr
