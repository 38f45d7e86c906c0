"""The orchestrator's side of one worker process: start it, read its events, signal it."""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from uav_sim.ros.launch.protocol import STOP_TIMEOUT_S, Command, Event, command_line, parse_event

if TYPE_CHECKING:
    from uav_sim.config.scenario import Scenario


@dataclass
class Worker:
    """A worker process, what it said so far, and how it ended."""

    name: str
    nodes: list[str]
    proc: subprocess.Popen
    log: Path | None = None
    ready: bool = False
    done: bool = False
    recorded: bool = False
    faulted: bool = False  # killed by an injected fault: its exit is expected
    respawn_of: str | None = None  # a respawn: the killed node this process took over
    standby_of: str | None = None  # a respawn's warm standby of this node (ros.nodes.standby)
    reports: list[dict] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    reported: bool = False  # it sent every report and closed its bag (its tear-down is all that is left)

    def send(self, command: Command, *args: object) -> None:
        """One command line on the worker's stdin (a worker that is gone is not an error)."""
        with contextlib.suppress(BrokenPipeError, OSError, ValueError):
            self.proc.stdin.write(command_line(command, *args) + "\n")
            self.proc.stdin.flush()


def start_worker(nodes: list[str], cmd: list[str], env: dict[str, str], log: Path, sink: queue.Queue,
                 suffix: str = "") -> Worker:
    """Start a worker process (its own session, stderr to its log); its events go to `sink`.
    Its name: uav_1+uav_2, or uav_1..uav_24 for more than three nodes, then the suffix."""
    with open(log, "w") as log_file:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log_file,
                                text=True, env=env, start_new_session=True)
    name = ("+".join(nodes) if len(nodes) <= 3 else f"{nodes[0]}..{nodes[-1]}") + suffix
    w = Worker(name, nodes, proc, log=log)
    threading.Thread(target=_pump, args=(w, sink), daemon=True).start()
    return w


def _pump(worker: Worker, sink: queue.Queue) -> None:
    for line in worker.proc.stdout:
        event = parse_event(line)
        if event is not None:
            sink.put((worker, event))
    sink.put((worker, {"event": Event.EXIT.value}))


def kill_group(proc: subprocess.Popen, sig: int) -> None:
    """A signal to the process and everything it started (its session's group)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)


def log_tail(log: Path | None) -> str:
    """The last non-empty line of a worker's log (what it died of, most often)."""
    if not log or not log.exists():
        return ""
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1][:300] if lines else ""


def not_done(workers: list[Worker]) -> str:
    """The nodes of workers that have not said DONE, each with its log's last line (what it waits for)."""
    parts = []
    for w in (w for w in workers if not w.done):
        tail = log_tail(w.log)
        parts.append(", ".join(w.nodes) + (f" (its log: {tail})" if tail else ""))
    return "; ".join(parts)


def stop_workers(workers: list[Worker], events: queue.Queue) -> tuple[list[str], list[str]]:
    """STOP every worker, wait for their reports and exits, kill whatever is left.

    Returns (workers killed in their tear-down after every report was in: nothing lost;
    errors: a worker that failed while stopping, or did not stop in time).
    """
    for w in workers:
        if w.proc.poll() is None:
            w.send(Command.STOP)
    killed = _wait_or_kill(workers)
    # the reports still queued, and any error a worker had while stopping (a bag its recorder
    # could not finish)
    errors = []
    while True:
        try:
            worker, event = events.get_nowait()
        except queue.Empty:
            break
        kind = event.get("event")
        if kind == Event.REPORT:
            worker.reports.append(event)
        elif kind == Event.REPORTED:
            worker.reported = True
        elif kind == Event.ERROR:
            errors.append(f"worker {worker.name} failed while stopping: {event.get('message')} (log: {worker.log})")
    # one that had sent every report and closed its bag hung in rclpy's or Fast DDS's
    # tear-down (it exits by itself TEARDOWN_S after its reports): nothing is lost
    errors += [f"worker {w.name} did not stop within {STOP_TIMEOUT_S:.0f} s (killed; its stacks: {w.log})"
               for w in killed if not w.reported]
    return [w.name for w in killed if w.reported], errors


def _wait_or_kill(workers: list[Worker]) -> list[Worker]:
    """Wait up to STOP_TIMEOUT_S in all for the workers to exit; SIGKILL the rest, and return them."""
    deadline = time.monotonic() + STOP_TIMEOUT_S
    killed = []
    for w in workers:
        try:
            w.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            kill_group(w.proc, signal.SIGKILL)
            w.proc.wait()
            killed.append(w)
    return killed


def terminate_workers(workers: list[Worker]) -> None:
    """Clean-up on failure or interrupt: SIGTERM (recorders close their bag), then SIGKILL."""
    for w in workers:
        if w.proc.poll() is None:
            w.send(Command.STOP)
            kill_group(w.proc, signal.SIGTERM)
    _wait_or_kill(workers)
    for w in workers:
        kill_group(w.proc, signal.SIGKILL)  # anything the worker itself started


def short_topics(counts: dict[str, int], s: Scenario) -> str:
    """What a recorder's latest counts lack, for the error of a mission whose bag stays short."""
    from uav_msgs_py.topics import expected_messages

    want = {t: expected_messages(t, s.steps, s.n) for t in counts}
    short = {t: c for t, c in counts.items() if c < want[t]}
    if not short:
        return "no count from the recorder"
    listed = ", ".join(f"{t} {c}/{want[t]}" for t, c in sorted(short.items())[:6])
    return f"short: {listed}" + (f" and {len(short) - 6} more topics" if len(short) > 6 else "")


def start_discovery_server(address: str, log: Path) -> subprocess.Popen:
    """The Fast DDS discovery server of the wheels at HOST:PORT, its output to `log`."""
    from uav_sim.ros.launch.layout import discovery_server_command

    cmd, env = discovery_server_command(address)
    with open(log, "w") as log_file:
        return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log_file, stderr=log_file, env=env,
                                start_new_session=True)


def stop_process(proc: subprocess.Popen, timeout: float = 5.0) -> None:
    """SIGTERM to a helper process's group, SIGKILL if it is still there after `timeout`."""
    if proc.poll() is not None:
        return
    kill_group(proc, signal.SIGTERM)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_group(proc, signal.SIGKILL)
        proc.wait()
