"""What every test folder shares: paths, markers, running the CLI, a free ROS domain, clean-up.

Folders: ``test/unit`` (no ROS graph; ``make test-fast`` runs ``-m "not slow and not ros"`` there),
``test/graph`` (real rclpy nodes on a domain of their own) and ``test/system`` (faults, loss,
several hosts, docker). Markers, registered in pyproject.toml: ``ros`` (starts ROS nodes or needs
rclpy; every test under test/graph and test/system gets it here), ``slow`` (more than a few
seconds) and ``root`` (network namespaces or nftables).

One helper of each kind:

- ``run_cli(args, capsys)`` calls ``uav_sim.cli.main`` in this process; ``run_cli_process(args)``
  runs ``python -m uav_sim.cli`` (``CLI``) in a child. Both give a ``CliRun`` whose ``record`` is
  the JSON that ``--json`` printed.
- ``ros_domain``: a ROS_DOMAIN_ID no other run on this host holds (domain_coordinator), for a test
  that passes ``--domain`` or starts ROS processes itself; ``domain_env`` sets it for a child.
- ``no_strays``: kills whatever a run under the test's ``tmp_path`` left running and fails the
  test for it only if the test has not failed already, so the first failure is the one reported.
  Module-scoped fixtures, which have no test outcome to look at, use ``reaped(root)``.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
PAPER = CONFIG / "paper.yaml"  # the paper's six UAVs: 1,200 steps of 10 ms
LINE3 = CONFIG / "examples" / "line3.yaml"  # three UAVs on a line: the shortest graph run
CLI = [sys.executable, "-m", "uav_sim.cli"]  # the command line, as a user types `uav-formation`

ROS_FOLDERS = ("graph", "system")  # every test here starts ROS processes (or sits beside those that do)
_REPORTS = pytest.StashKey[dict]()


@pytest.hookimpl(tryfirst=True)  # before -m deselects: the folder's marker must be on the item by then
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark every test under test/graph and test/system `ros`."""
    for item in items:
        parts = item.path.relative_to(ROOT / "test").parts
        if parts[0] in ROS_FOLDERS:
            item.add_marker(pytest.mark.ros)


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    """Keep each phase's report on the item, for fixtures that must know whether the test failed."""
    report = yield
    item.stash.setdefault(_REPORTS, {})[report.when] = report
    return report


def _has_failed(item: pytest.Item) -> bool:
    return any(r.failed for r in item.stash.get(_REPORTS, {}).values())


# --- the CLI ---------------------------------------------------------------------------------------

class CliRun(NamedTuple):
    """One CLI call: exit code, stdout, stderr (unpacks as ``code, out, err``)."""

    code: int
    out: str
    err: str

    @property
    def record(self) -> Any:
        """The JSON on stdout's last line (`--json` prints one record, or a list of them); None if stdout is empty."""
        lines = self.out.strip().splitlines()
        if not lines:
            return None
        try:
            return json.loads(lines[-1])
        except json.JSONDecodeError:
            tail = f"stdout does not end in JSON: {lines[-1][:300]!r}\nstderr: {self.err[-800:]}"
            raise AssertionError(tail) from None

    def ok(self, *codes: int) -> CliRun:
        """Assert the exit code is one of codes (default 0), showing stderr's tail if not; returns self."""
        assert self.code in (codes or (0,)), f"exit {self.code}:\n{self.err[-1500:]}"
        return self


def bag_steps(bag: Path, dt_ns: int, with_messages: bool = False) -> dict[str, list]:
    """topic -> the step of each recorded message, from its stamp (header stamp; a Clock's time), not
    from its log time, which is later for a message that reached the recorder late (records.splitbag).
    Messages with neither (marker arrays) are left out. with_messages: (step, message) pairs."""
    from rosbags.highlevel import AnyReader

    steps: dict[str, list] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamp = msg.header.stamp if hasattr(msg, "header") else getattr(msg, "clock", None)
            if stamp is not None:
                k = (stamp.sec * 1_000_000_000 + stamp.nanosec) // dt_ns
                steps.setdefault(conn.topic, []).append((k, msg) if with_messages else k)
    return steps


def run_cli(args: Sequence[str | os.PathLike], capsys: pytest.CaptureFixture) -> CliRun:
    """Call `uav_sim.cli.main(args)` in this process; what it prints is captured with capsys."""
    from uav_sim.cli import main

    capsys.readouterr()  # what was printed before is not this call's
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return CliRun(code, out, err)


def run_cli_process(args: Sequence[str | os.PathLike], timeout: float = 300, **kwargs: Any) -> CliRun:
    """Run `python -m uav_sim.cli *args` as a child process (the way a user types it) and wait for it."""
    r = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout, **kwargs)
    return CliRun(r.returncode, r.stdout, r.stderr)


# --- ROS domains -----------------------------------------------------------------------------------

@pytest.fixture
def ros_domain() -> Iterator[int]:
    """A ROS_DOMAIN_ID reserved for this test alone (domain_coordinator); released afterwards."""
    from domain_coordinator import domain_id

    with domain_id() as domain:
        yield domain


def domain_env(domain: int) -> dict[str, str]:
    """This process's environment for a child on `domain`, with discovery kept on localhost."""
    return {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


# --- processes a run left behind ---------------------------------------------------------------------

def alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is gone for every purpose but its process-table entry
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def kill_strays(run_json: Path) -> list[int]:
    """SIGKILL every still-running process a run directory records; returns their pids."""
    if not run_json.exists():
        return []
    strays = [p for p in json.loads(run_json.read_text())["pids"].values() if alive(p)]
    for p in strays:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p, signal.SIGKILL)
    return strays


def reap(root: Path) -> list[int]:
    """Kill what every run under root (its `NAME.run/run.json`, at any depth) left running; returns the pids."""
    return [pid for run_dir in sorted(root.rglob("*.run")) for pid in kill_strays(run_dir / "run.json")]


@pytest.fixture
def no_strays(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Path]:
    """Yield tmp_path / "bag"; afterwards kill every process a run under tmp_path left running.

    Strays fail a test that passed (or skipped); a test that failed already keeps its own failure.
    """
    yield tmp_path / "bag"
    strays = reap(tmp_path)
    if strays and not _has_failed(request.node):
        pytest.fail(f"processes left running: {strays}", pytrace=False)


@contextlib.contextmanager
def foreign_publisher(code: str, domain: int, *args: str) -> Iterator[int]:
    """Run `code` (a Python program that prints "ready" once its publishers exist) as a second
    rclpy process on `domain`, the way an intruder on the mission's domain would; yields the
    domain, and kills the process group afterwards whatever happened."""
    proc = subprocess.Popen([sys.executable, "-c", code, *args], env=domain_env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
        yield domain
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()


def listener_program(msg_class: str, record: str, qos: str = "10") -> str:
    """A program for foreign_publisher that subscribes to argv[2] with `msg_class` ("sensor_msgs.msg.JointState")
    and writes, after every message, the list of `record` (a Python expression of `msg`) as JSON to argv[1]."""
    module, _, name = msg_class.rpartition(".")
    return textwrap.dedent(f"""
        import json, os, sys
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from {module} import {name}

        out = sys.argv[1]
        rclpy.init()
        node = rclpy.create_node("listener")
        got = []

        def heard(msg):
            got.append({record})
            with open(out + ".tmp", "w") as f:
                json.dump(got, f)
            os.replace(out + ".tmp", out)

        node.create_subscription({name}, sys.argv[2], heard, {qos})
        print("ready", flush=True)
        rclpy.spin(node)
    """)


def heard_messages(path: Path, n: int, timeout_s: float = 5.0) -> list:
    """What a listener_program wrote to `path`, once it holds n messages (or after timeout_s)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and len(json.loads(path.read_text()) if path.is_file() else []) < n:
        time.sleep(0.05)
    return json.loads(path.read_text()) if path.is_file() else []


@contextlib.contextmanager
def reaped(root: Path) -> Iterator[None]:
    """`no_strays` for a module-scoped fixture: on leaving the block kill what the runs under root left
    running, and raise for them only if the block itself raised nothing."""
    try:
        yield
    except BaseException:
        reap(root)
        raise
    strays = reap(root)
    assert not strays, f"processes left running: {strays}"


# --- scenarios -------------------------------------------------------------------------------------

@pytest.fixture
def paper_yaml() -> dict:
    """The paper scenario as a plain mapping, to change and write back."""
    return yaml.safe_load(PAPER.read_text())


@pytest.fixture
def write_scenario(tmp_path):
    """Write a scenario mapping to a YAML file inside tmp_path and return its path."""

    def _write(data: dict, name: str = "scenario.yaml") -> Path:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        return path

    return _write
