"""One mission spread over several "hosts": Linux network namespaces joined by a bridge.

Three namespaces (UAVs 1-3; UAVs 4-6; leader + clock + recorder) each run their part of
the paper scenario's lockstep graph with `uav-formation run --only/--role`, discovering
each other over the subnet (multicast on the veth links) with UDP as the only transport,
so every message crosses the namespaces' network stacks. The bag must hold every topic
and the metrics must equal the single-host (in-process) run exactly. A second test joins
two parts on one host through a Fast DDS discovery server started by one of them.

Needs root and `ip netns` (CI runs as root); elsewhere the namespace test is skipped and
says why.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import CONFIG, kill_strays
from uav_msgs_py.topics import all_topics, expected_messages
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.cli.commands import run_inproc
from uav_sim.records.bagio import read_bag

PAPER = CONFIG / "paper.yaml"
CLI = [sys.executable, "-m", "uav_sim.cli"]
PARTS = {"a": ["--only", "uav_1,uav_2,uav_3"], "b": ["--only", "uav_4,uav_5,uav_6"],
         "c": ["--role", "leader,clock,recorder"]}


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


def _netns_unavailable() -> str | None:
    if os.geteuid() != 0:
        return "network namespaces need root (CI runs as root)"
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    probe = f"uavprobe{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except subprocess.CalledProcessError as exc:
        return f"cannot create a network namespace: {exc.stderr.strip()}"
    _ip("netns", "del", probe)
    return None


@pytest.fixture
def namespaces():
    """One namespace per part on one bridge (uav_sim.ros.transport.netns, no loss rule); removed after."""
    from uav_sim.ros.transport.netns import NamespaceNet

    reason = _netns_unavailable()
    if reason:
        pytest.skip(reason)
    net = NamespaceNet(f"uavt{os.getpid() % 100000}")
    try:
        for k in PARTS:
            net.add_host(k, radio=False)
        yield dict(net.hosts)
    finally:
        net.close()


def _run_parts(commands: dict[str, list[str]], tmp_path: Path, timeout: float = 400) -> dict[str, tuple]:
    """Start every part at once; wait for all; on any failure kill them all. -> {part: (rc, out, err)}."""
    procs = {k: subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 start_new_session=True, cwd=tmp_path) for k, cmd in commands.items()}
    results = {}
    try:
        for k, p in procs.items():
            out, err = p.communicate(timeout=timeout)
            results[k] = (p.returncode, out, err)
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.communicate()
        for run_json in tmp_path.glob("*.run/run.json"):
            assert not kill_strays(run_json), f"processes left running by {run_json.parent.name}"
    return results


def _check_bag_and_metrics(bag: Path, record: dict) -> None:
    from rosbags.highlevel import AnyReader

    s = read_bag(bag).scenario
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {t: expected_messages(t, s.steps, s.n) for t in all_topics(s.n, lockstep=True)}
    single = run_inproc(str(PAPER), "ref_pd", [], None)
    for key in METRIC_KEYS:
        assert record[key] == single[key], key


def test_three_namespaces_fly_the_paper_mission_over_udp(namespaces, tmp_path):
    from domain_coordinator import domain_id

    with domain_id() as domain:
        commands = {k: ["ip", "netns", "exec", ns, *CLI, "run", "--config", str(PAPER), "--mode", "lockstep",
                        "--domain", str(domain), "--discovery", "subnet", "--transport", "udp",
                        "--bag", str(tmp_path / f"part_{k}"), "--json", *PARTS[k]]
                    for k, ns in namespaces.items()}
        results = _run_parts(commands, tmp_path)
    failed = {k: err[-600:] for k, (rc, _, err) in results.items() if rc != 0}
    assert not failed, f"parts failed: {failed}"
    parts = {k: json.loads(out.strip().splitlines()[-1]) for k, (_, out, _) in results.items()}
    assert parts["a"]["part"] == ["uav_1", "uav_2", "uav_3"] and parts["b"]["part"] == ["uav_4", "uav_5", "uav_6"]
    _check_bag_and_metrics(tmp_path / "part_c", parts["c"])


def test_two_parts_join_through_a_discovery_server(tmp_path):
    from domain_coordinator import domain_id

    port = 11811 + os.getpid() % 2000
    server = f"127.0.0.1:{port}"
    with domain_id() as domain:
        base = [*CLI, "run", "--config", str(PAPER), "--mode", "lockstep", "--domain", str(domain),
                "--discovery-server", server, "--json"]
        results = _run_parts({"uavs": [*base, "--role", "uav", "--bag", str(tmp_path / "uavs")],
                              "rest": [*base, "--role", "leader,clock,recorder", "--start-discovery-server",
                                       "--bag", str(tmp_path / "rest")]}, tmp_path)
    failed = {k: err[-600:] for k, (rc, _, err) in results.items() if rc != 0}
    assert not failed, f"parts failed: {failed}"
    record = json.loads(results["rest"][1].strip().splitlines()[-1])
    _check_bag_and_metrics(tmp_path / "rest", record)
    info = json.loads((tmp_path / "rest.run" / "run.json").read_text())
    assert info["discovery_server"] == server and "discovery_server" in info["pids"]


def test_a_node_in_two_parts_is_refused(tmp_path):
    from domain_coordinator import domain_id

    with domain_id() as domain:
        base = [*CLI, "run", "--config", str(PAPER), "--mode", "lockstep", "--domain", str(domain)]
        results = _run_parts({"x": [*base, "--role", "uav", "--bag", str(tmp_path / "x")],
                              "y": [*base, "--only", "uav_1", "--role", "leader,clock,recorder",
                                    "--bag", str(tmp_path / "y")]}, tmp_path, timeout=200)
    errors = [err for rc, _, err in results.values() if rc != 0]
    assert errors and any("uav_1 (also in" in e for e in errors), results


def test_partial_run_needs_a_domain_and_valid_names(capsys, tmp_path):
    from domain_coordinator import domain_id

    from uav_sim.cli.commands import main

    bag = str(tmp_path / "bag")  # refused before anything starts; were it not, nothing leaves tmp_path
    assert main(["run", "--config", str(PAPER), "--mode", "lockstep", "--only", "uav_1", "--bag", bag]) == 2
    assert "needs --domain" in capsys.readouterr().err
    with domain_id() as domain:  # a reserved domain, so a wrongly started part could hear no other run
        assert main(["run", "--config", str(PAPER), "--mode", "lockstep", "--only", "uav_9", "--domain", str(domain),
                     "--bag", bag]) == 2
        assert "no node 'uav_9'" in capsys.readouterr().err
        assert main(["run", "--config", str(PAPER), "--mode", "realtime", "--role", "clock", "--domain",
                     str(domain), "--bag", bag]) == 2
        assert "only in lockstep" in capsys.readouterr().err
    assert main(["run", "--config", str(PAPER), "--mode", "lockstep", "--discovery-server", "nohost",
                 "--bag", bag]) == 2
    assert "HOST:PORT" in capsys.readouterr().err
