"""The offline half runs without ROS: every offline module imports; score, report and load_bag work.

Each check runs in a fresh interpreter whose import system refuses rclpy and every ROS
message package (a sys.meta_path finder raising ImportError), as on a machine with no ROS
wheels. lint-imports checks the static imports; this also catches an import made at run
time (a lazy import inside a function, importlib).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import LINE3, reaped
from uav_sim.analysis.metrics import METRIC_KEYS

# Prepended to every script: the top-level names of the ROS 2 wheels (rclpy, the rcl/rmw/rosidl
# layers, the message and interface packages) cannot be imported. rosbags and mcap are not ROS.
NO_ROS = """
import importlib.abc, sys
ROS_NAMES = {"rclpy", "rcl", "rmw", "builtin_interfaces", "domain_coordinator", "ament_index_python", "launch",
             "launch_ros", "tracetools", "rpyutils", "fastrtps", "fastcdr"}
ROS_PREFIXES = ("rcl_", "rmw_", "rosidl", "rosbag2", "ros_", "ament_")
ROS_SUFFIXES = ("_msgs", "_interfaces", "_srvs")

class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.partition(".")[0]
        if top in ROS_NAMES or top.startswith(ROS_PREFIXES) or top.endswith(ROS_SUFFIXES):
            raise ImportError(f"no ROS here: {name}")
        return None

sys.meta_path.insert(0, NoRos())
"""

# The modules that may import ROS: the node graph and the rclpy message builders.
ROS_MODULES = ("uav_sim.ros", "uav_msgs_py.convert")


def run_without_ros(script: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run NO_ROS + script in a new interpreter (sys.argv[1:] = args); output captured as text."""
    return subprocess.run([sys.executable, "-c", NO_ROS + script, *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def test_the_blocker_refuses_ros():
    """Without this, every other test here would pass on a machine that simply has ROS."""
    out = run_without_ros("""
for name in ("rclpy", "geometry_msgs.msg", "nav_msgs", "sensor_msgs", "rosgraph_msgs", "std_msgs",
             "visualization_msgs", "diagnostic_msgs", "rcl_interfaces", "uav_msgs_py.convert"):
    try:
        __import__(name)
    except ImportError:
        continue
    sys.exit(f"imported {name}")
import rosbags.highlevel, mcap  # the bag readers are plain Python, not ROS
""")
    assert out.returncode == 0, out.stderr


def test_every_offline_module_imports_without_ros():
    """Every module outside uav_sim.ros and uav_msgs_py.convert imports (test_wheel flies without ROS wheels)."""
    out = run_without_ros(f"""
import importlib, pkgutil
import uav_consensus, uav_msgs_py, uav_reference_ctrl, uav_sim
failed, count = [], 0
for pkg in (uav_consensus, uav_reference_ctrl, uav_msgs_py, uav_sim):
    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if m.name.startswith({ROS_MODULES!r}) or m.name.endswith("__main__"):
            continue
        count += 1
        try:
            importlib.import_module(m.name)
        except ImportError as exc:
            failed.append(f"{{m.name}}: {{exc}}")
print(count)
sys.exit("\\n".join(failed) or None)
""")
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) > 40  # the walk found the packages


@pytest.fixture(scope="module")
def line3_bag(tmp_path_factory) -> Path:
    """A lockstep bag of the 3-UAV mission, recorded once by the ROS graph (normal interpreter)."""
    from uav_sim.cli import main

    runs = tmp_path_factory.mktemp("runs")
    bag = runs / "line3" / "ref_pd-lockstep"
    with reaped(runs):
        assert main(["run", "--mode", "lockstep", "--config", str(LINE3), "--variant", "ref_pd", "--bag", str(bag),
                     "--json"]) == 0
    return bag


@pytest.mark.ros
@pytest.mark.slow
def test_score_report_and_load_bag_without_ros(line3_bag, tmp_path):
    """One interpreter for the three (each start imports numpy, numba and pandas again)."""
    report = tmp_path / "report"
    out = run_without_ros("""
import json
from uav_sim.analysis import load_bag
from uav_sim.cli import main
bag, report = sys.argv[1:]
f = load_bag(bag)
print(json.dumps({"rows": len(f.uavs), "x_known": bool(f.uavs["x"].notna().all())}))
code = main(["score", bag, "--json"]) or main(["report", bag, "--out", report])
sys.exit(code)
""", str(line3_bag), str(report), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    loaded, scored = (json.loads(line) for line in out.stdout.splitlines()[:2])
    assert loaded == {"rows": 3 * 201, "x_known": True}
    result = json.loads((line3_bag.with_name(line3_bag.name + ".run") / "result.json").read_text())
    for key in METRIC_KEYS:
        assert scored[key] == result[key], key  # the numbers the run printed, without ROS
    assert (report / "report.md").is_file() and len(list(report.glob("*.png"))) >= 1
