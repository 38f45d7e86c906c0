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
from pathlib import Path

import pytest

from conftest import CLI, PAPER, run_cli
from uav_msgs_py.topics import bag_topics, expected_messages
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc
from uav_sim.records.bagio import read_bag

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
    """Start every part at once; wait for all; on any failure kill them all. -> {part: (rc, out, err)}.

    What the parts' runs left running is for the test's `no_strays` (every run lies under tmp_path)."""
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
    return results


def _check_bag_and_metrics(bag: Path, record: dict) -> None:
    from rosbags.highlevel import AnyReader

    s = read_bag(bag).scenario
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {t: expected_messages(t, s.steps, s.n) for t in bag_topics(s.n, lockstep=True)}
    single = run_inproc(str(PAPER), "ref_pd", [], None)
    for key in METRIC_KEYS:
        assert record[key] == single[key], key


@pytest.mark.slow
@pytest.mark.root
def test_three_namespaces_fly_the_paper_mission_over_udp(namespaces, ros_domain, no_strays, tmp_path):
    commands = {k: ["ip", "netns", "exec", ns, *CLI, "run", "--config", str(PAPER), "--mode", "lockstep",
                    "--domain", str(ros_domain), "--discovery", "subnet", "--transport", "udp",
                    "--bag", str(tmp_path / f"part_{k}"), "--json", *PARTS[k]]
                for k, ns in namespaces.items()}
    results = _run_parts(commands, tmp_path)
    failed = {k: err[-600:] for k, (rc, _, err) in results.items() if rc != 0}
    assert not failed, f"parts failed: {failed}"
    parts = {k: json.loads(out.strip().splitlines()[-1]) for k, (_, out, _) in results.items()}
    assert parts["a"]["part"] == ["uav_1", "uav_2", "uav_3"] and parts["b"]["part"] == ["uav_4", "uav_5", "uav_6"]
    _check_bag_and_metrics(tmp_path / "part_c", parts["c"])


@pytest.mark.slow
def test_two_parts_join_through_a_discovery_server(ros_domain, no_strays, tmp_path):
    port = 11811 + os.getpid() % 2000
    server = f"127.0.0.1:{port}"
    base = [*CLI, "run", "--config", str(PAPER), "--mode", "lockstep", "--domain", str(ros_domain),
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


@pytest.mark.slow
def test_a_node_in_two_parts_is_refused(ros_domain, no_strays, tmp_path):
    base = [*CLI, "run", "--config", str(PAPER), "--mode", "lockstep", "--domain", str(ros_domain)]
    results = _run_parts({"x": [*base, "--role", "uav", "--bag", str(tmp_path / "x")],
                          "y": [*base, "--only", "uav_1", "--role", "leader,clock,recorder",
                                "--bag", str(tmp_path / "y")]}, tmp_path, timeout=200)
    errors = [err for rc, _, err in results.values() if rc != 0]
    assert errors and any("uav_1 (also in" in e for e in errors), results


def test_partial_run_needs_a_domain_and_valid_names(capsys, ros_domain, no_strays):
    bag = no_strays  # refused before anything starts; were it not, nothing leaves tmp_path
    code, _, err = run_cli(["run", "--config", PAPER, "--mode", "lockstep", "--only", "uav_1", "--bag", bag], capsys)
    assert code == 2 and "needs --domain" in err
    # on a reserved domain, so that a wrongly started part could hear no other run
    code, _, err = run_cli(["run", "--config", PAPER, "--mode", "lockstep", "--only", "uav_9", "--domain", ros_domain,
                            "--bag", bag], capsys)
    assert code == 2 and "no node 'uav_9'" in err
    code, _, err = run_cli(["run", "--config", PAPER, "--mode", "realtime", "--role", "clock", "--domain", ros_domain,
                            "--bag", bag], capsys)
    assert code == 2 and "only in lockstep" in err
    code, _, err = run_cli(["run", "--config", PAPER, "--mode", "lockstep", "--discovery-server", "nohost",
                            "--bag", bag], capsys)
    assert code == 2 and "HOST:PORT" in err
