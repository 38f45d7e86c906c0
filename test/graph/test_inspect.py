"""Inspection commands (topic list/echo/hz/bw/info/pub, node list/info, graph) against a live mission.

One realtime mission of the paper scenario runs on its own domain (domain_coordinator,
localhost discovery) for the module; every command runs as the installed console script,
the way a user types it. The mission is interrupted and its processes reaped at the end,
even when a test fails.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest

from conftest import CLI, PAPER, reaped, run_cli_process
from uav_msgs_py.topics import LEADER_NODE, RECORDER_NODE, VIEW_NODE, all_topics, uav_name
from uav_sim.config.scenario import ConfigError, load_scenario
from uav_sim.ros.introspect import live as ins


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """A realtime mission in the background (600 s, interrupted after the tests): yields (domain, run dir, cwd)."""
    from domain_coordinator import domain_id  # module-scoped: the function-scoped ros_domain fixture cannot serve

    tmp = tmp_path_factory.mktemp("inspect")
    bag = tmp / "runs" / "rt"
    with domain_id() as domain, reaped(tmp):
        proc = subprocess.Popen([*CLI, "run", "--config", str(PAPER), "--mode", "realtime", "--set", "duration=600",
                                 "--bag", str(bag), "--domain", str(domain)], cwd=tmp,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        run_dir = bag.with_name("rt.run")
        try:
            deadline = time.monotonic() + 90
            while not _started(run_dir):
                assert proc.poll() is None, f"mission ended early: {proc.communicate()[1][-500:]}"
                assert time.monotonic() < deadline, "mission did not start within 90 s"
                time.sleep(0.2)
            yield domain, run_dir, tmp
        finally:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()


def _started(run_dir: Path) -> bool:
    """The orchestrator records `started_at` in run.json once every endpoint has matched."""
    try:
        return "started_at" in json.loads((run_dir / "run.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return False


@pytest.mark.slow
def test_topic_list_shows_every_topic_with_types(mission):
    domain, _, tmp = mission
    r = run_cli_process(["topic", "list", "-t", "--domain", str(domain)], timeout=60, cwd=tmp)
    assert r.code == 0, r.err
    listed = dict(re.fullmatch(r"(\S+) \[(.+)\]", line).groups() for line in r.out.splitlines())
    s = load_scenario(PAPER)
    for topic, type_name in all_topics(s.n, lockstep=False).items():
        assert listed.get(topic) == type_name, topic
    assert not any(ins.hidden(t) for t in listed)


@pytest.mark.slow
def test_domain_found_from_the_run_directory(mission):
    _, run_dir, tmp = mission
    by_run = run_cli_process(["topic", "list", "--run", str(run_dir)], timeout=60)
    newest = run_cli_process(["topic", "list"], timeout=60, cwd=tmp)  # no flag: the newest live run under ./runs
    assert by_run.code == 0 and newest.code == 0, by_run.err + newest.err
    assert "/uav_1/state" in by_run.out.split() and "/uav_6/maxdist" in newest.out.split()


@pytest.mark.slow
def test_echo_once_prints_one_state_message(mission):
    domain, _, tmp = mission
    r = run_cli_process(["topic", "echo", "/uav_1/state", "--once", "--domain", str(domain)], timeout=60, cwd=tmp)
    assert r.code == 0, r.err
    docs = [d for d in r.out.split("---\n") if d.strip()]
    assert len(docs) == 1
    import yaml

    msg = yaml.safe_load(docs[0])
    assert (msg["header"]["frame_id"], msg["child_frame_id"]) == ("world", "uav_1")
    assert set(msg["pose"]["pose"]["position"]) == {"x", "y", "z"}
    field = run_cli_process(["topic", "echo", "/uav_1/consensus", "--once", "--field", "position", "--domain", domain],
                            timeout=60, cwd=tmp)
    values = yaml.safe_load(field.out.split("---\n")[0])
    assert field.code == 0 and len(values) == 6 and all(isinstance(v, float) for v in values)


@pytest.mark.slow
def test_hz_reports_about_100_hz_in_realtime(mission):
    domain, _, tmp = mission
    r = run_cli_process(["topic", "hz", "/uav_1/state", "--duration", "4", "--domain", domain], timeout=60, cwd=tmp)
    assert r.code == 0, r.err
    rates = [float(x) for x in re.findall(r"average rate: ([0-9.]+)", r.out)]
    assert rates, r.out
    assert 80.0 < rates[-1] < 120.0, r.out


@pytest.mark.slow
def test_info_counts_endpoints_and_shows_qos(mission):
    domain, _, tmp = mission
    r = run_cli_process(["topic", "info", "/leader/reference", "-v", "--domain", str(domain)], timeout=60, cwd=tmp)
    assert r.code == 0, r.err
    s = load_scenario(PAPER)
    linked = int(s.graph.leader_links.astype(bool).sum())
    # subscribers: the linked UAVs and the recorder (the formation view reads the recorder's stream)
    assert "Type: sensor_msgs/msg/JointState" in r.out
    assert "Publisher count: 1" in r.out and f"Subscription count: {linked + 1}" in r.out
    assert "Node name: virtual_leader" in r.out and "Reliability: RELIABLE" in r.out
    # the line ros2 topic info -v has (rclpy's TopicEndpointInfo), the hash as rosbags computes it
    from rosbags.typesys import Stores, get_typestore

    want = get_typestore(Stores.ROS2_JAZZY).hash_rihs01("sensor_msgs/msg/JointState")
    assert r.out.count(f"Topic type hash: {want}") == 1 + linked + 1, r.out


@pytest.mark.slow
def test_node_list_has_every_node(mission):
    domain, _, tmp = mission
    r = run_cli_process(["node", "list", "--domain", str(domain)], timeout=60, cwd=tmp)
    assert r.code == 0, r.err
    s = load_scenario(PAPER)
    expected = {f"/{uav_name(i)}" for i in range(s.n)} | {f"/{n}" for n in (LEADER_NODE, RECORDER_NODE, VIEW_NODE)}
    assert set(r.out.split()) == expected


@pytest.mark.slow
def test_graph_reports_the_scenarios_edges(mission):
    domain, _, tmp = mission
    # scenario and mode from ./runs/rt.run
    r = run_cli_process(["graph", "--domain", domain, "--json"], timeout=60, cwd=tmp)
    assert r.code == 0, r.out + r.err
    doc = json.loads(r.out)
    s = load_scenario(PAPER)
    assert doc["ok"] and not doc["absent"] and not doc["extra"]
    expected = ins.expected_links(s, "realtime")
    assert {u: set(v["heard"]) for u, v in doc["links"].items()} == expected
    text = run_cli_process(["graph", "--domain", str(domain), "--config", str(PAPER), "--mode", "realtime"], timeout=60)
    n_links = sum(len(v) for v in expected.values())
    assert f"{n_links} in the scenario, {n_links} live, 0 missing, 0 unexpected" in text.out


# --- pure parts ---------------------------------------------------------------------------------

def test_compare_links_calls_out_missing_and_unexpected():
    expected = {"uav_1": {"leader", "uav_2"}, "uav_2": {"uav_1"}, "uav_3": {"uav_2"}}
    live = {"uav_1": {"uav_2"}, "uav_2": {"uav_1", "uav_3"}, "uav_4": set()}
    diff = ins.compare_links(expected, live)
    rows = {u: (m, x) for u, _, m, x in diff.rows}
    assert rows["uav_1"] == (["leader"], []) and rows["uav_2"] == ([], ["uav_3"])
    assert diff.absent == ["uav_3"] and diff.extra == ["uav_4"] and not diff.ok
    text = "\n".join(ins.format_graph(diff, 7))
    assert "MISSING leader" in text and "UNEXPECTED uav_3" in text and "NODE NOT RUNNING" in text
    assert ins.compare_links(expected, {k: set(v) for k, v in expected.items()}).ok


@pytest.mark.slow
def test_bw_reports_the_state_topics_bytes_a_second_and_message_size(mission):
    import numpy as np

    from uav_msgs_py import cdr

    domain, _, tmp = mission
    r = run_cli_process(["topic", "bw", "/uav_1/state", "--duration", "3.5", "--domain", domain], timeout=60, cwd=tmp)
    assert r.code == 0, r.err
    assert r.out.startswith("Subscribed to [/uav_1/state]\n"), r.out
    size = len(cdr.OdometryWriter("uav_1").encode(0, np.zeros(12)))  # every state message has this size
    got = re.findall(r"([0-9.]+) KB/s from (\d+) messages\n\tMessage size mean: ([0-9.]+) KB min: ([0-9.]+) KB "
                     r"max: ([0-9.]+) KB", r.out)
    assert got, r.out
    rate, n, mean, low, high = got[-1]
    assert float(mean) == float(low) == float(high) == round(size / 1e3, 2) and int(n) == 100, r.out
    assert 0.6 * size * 100 / 1e3 < float(rate) < 1.4 * size * 100 / 1e3, r.out  # about 100 Hz


@pytest.mark.slow
def test_node_info_lists_a_uavs_endpoints_as_ros2_node_info_does(mission):
    from uav_sim.core.plan import mission_plan

    domain, _, tmp = mission
    r = run_cli_process(["node", "info", "/uav_1", "--domain", domain], timeout=60, cwd=tmp)
    assert r.code == 0, r.err
    lines = r.out.splitlines()
    assert lines[0] == "/uav_1"
    heads = [i for i, line in enumerate(lines) if line.startswith("  ") and not line.startswith("    ")]
    assert [lines[i].strip() for i in heads] == ["Subscribers:", "Publishers:", "Service Servers:", "Service Clients:",
                                                "Action Servers:", "Action Clients:"]
    section = {lines[i].strip(): lines[i + 1:j] for i, j in zip(heads, [*heads[1:], len(lines)], strict=True)}
    plan = next(p for p in mission_plan(load_scenario(PAPER), "realtime") if p.name == "uav_1")
    subs = {line.split(":")[0].strip() for line in section["Subscribers:"]}
    pubs = {line.split(":")[0].strip() for line in section["Publishers:"]}
    assert set(plan.subscribes) <= subs and set(plan.publishes) <= pubs, r.out
    assert "    /uav_1/state: nav_msgs/msg/Odometry" in section["Publishers:"]
    assert "    /uav_1/get_parameters: rcl_interfaces/srv/GetParameters" in section["Service Servers:"]
    assert section["Action Servers:"] == [""] and section["Action Clients:"] == [""]  # empty: one blank line
    missing = run_cli_process(["node", "info", "/nobody", "--wait", "1", "--domain", domain], timeout=60, cwd=tmp)
    assert missing.code == 2 and "no such node" in missing.err and len(missing.err.strip().splitlines()) == 1


def test_size_window_statistics_and_their_ros2_format():
    w = ins.SizeWindow(3, [])
    for t, n in ((0.0, 100), (0.5, 200), (1.0, 300), (1.5, 600)):
        w.add(t, n)
    st = w.stats(2.0)  # the last three: 1100 bytes since t = 0.5
    assert st == {"bytes_per_s": 1100 / 1.5, "mean": 1100 / 3, "min": 200, "max": 600, "n": 3}
    assert ins.format_bw(st) == "733.33 B/s from 3 messages\n\tMessage size mean: 366.67 B min: 200.00 B max: 600.00 B"
    big = {"bytes_per_s": 2.5e6, "mean": 25000.0, "min": 25000, "max": 25000, "n": 100}
    assert ins.format_bw(big).startswith("2.50 MB/s from 100 messages\n\tMessage size mean: 0.03 MB")
    assert ins.SizeWindow(3, [(0.0, 1)]).stats(1.0) is None


def test_rate_window_statistics():
    w = ins.RateWindow(3, [])
    for t in (0.0, 0.01, 0.02, 0.04, 0.05):
        w.add(t)
    st = w.stats()
    assert st["window"] == 4 and st["min_s"] == pytest.approx(0.01) and st["max_s"] == pytest.approx(0.02)
    assert st["rate_hz"] == pytest.approx(3 / 0.04)


def test_field_paths_and_bad_fields():
    data = {"a": {"b": [1.0, 2.0]}, "c": 3}
    assert ins.field_of(data, "a.b.1") == 2.0 and ins.field_of(data, "c") == 3 and ins.field_of(data, None) == data
    with pytest.raises(ConfigError, match="no field 'a.x'"):
        ins.field_of(data, "a.x")


@pytest.mark.slow
def test_target_errors_are_one_line_exit_2(tmp_path):
    r = run_cli_process(["topic", "list", "--domain", "999"], timeout=60)
    assert r.code == 2 and "0..232" in r.err and "Traceback" not in r.err
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    r = run_cli_process(["node", "list"], timeout=60, cwd=tmp_path, env=env)
    assert r.code == 2 and "no running mission found" in r.err
    r = run_cli_process(["graph", "--run", str(tmp_path)], timeout=60)
    assert r.code == 2 and "no run.json" in r.err
