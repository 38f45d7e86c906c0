"""A stock node with use_sim_time follows the lockstep /clock: rclpy's own TimeSource, its default
/clock subscription (depth 1, best effort) against the clock node's reliable publisher, and the
node's clock reads mission time, from 0 to the last step, never going back."""

from __future__ import annotations

import json
import textwrap
import time

import pytest

from conftest import LINE3, foreign_publisher, run_cli

pytestmark = [pytest.mark.ros, pytest.mark.slow]
# long enough (about 5 s of lockstep stepping) that a follower whose /clock subscription matches late
# (discovery: in clean-clone CI runs the follower heard no /clock of a 2 s or a 5 s mission, which
# step in under a second) still hears the mission to its end
DURATION_S = 30.0
LAST_NS = round(DURATION_S * 1e9)

FOLLOWER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    import rclpy.clock
    from rclpy.parameter import Parameter

    out = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("sim_time_follower", parameter_overrides=[Parameter("use_sim_time", value=True)])
    seen = []

    def sample():
        seen.append(node.get_clock().now().nanoseconds)
        with open(out + ".tmp", "w") as f:
            json.dump({"first": seen[0], "last": seen[-1], "distinct": len(set(seen)),
                       "went_back": any(b < a for a, b in zip(seen, seen[1:]))}, f)
        import os
        os.replace(out + ".tmp", out)

    node.create_timer(0.005, sample, clock=rclpy.clock.Clock())  # a wall-time timer reads the sim clock
    print("ready", flush=True)
    rclpy.spin(node)
""")


def test_a_stock_node_with_use_sim_time_follows_the_lockstep_clock(ros_domain, tmp_path, capsys):
    seen = tmp_path / "seen.json"
    with foreign_publisher(FOLLOWER, ros_domain, str(seen)) as domain:
        args = ["run", "--mode", "lockstep", "--config", LINE3, "--variant", "ref_pd", "--bag", tmp_path / "bag",
                "--domain", domain, "--set", f"duration={DURATION_S}", "--json"]
        record = run_cli(args, capsys).ok().record
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:  # its last samples, after the clock's last tick
            got = json.loads(seen.read_text()) if seen.is_file() else {}
            if got.get("last") == LAST_NS:
                break
            time.sleep(0.05)
    assert record["steps"] == round(DURATION_S / 0.01)
    assert got["first"] == 0  # before any /clock message, sim time is 0
    assert got["last"] == LAST_NS, got  # the last step's time: steps x 10 ms
    assert not got["went_back"] and got["distinct"] >= 10, got
