"""Orchestrator: start the mission's worker processes, run it, stop everything.

Layout on disk for a bag runs/x:
  runs/x/        the rosbag2 bag (metadata.yaml, x.mcap, scenario.yaml)
  runs/x.run/    the run directory: scenario.yaml, params.yaml (ROS parameter file of every
                 node), run.json (domain id, processes, mode), logs/<worker>.log, result.json

What goes over the wire between this process and the workers is in protocol.py; the options
come from uav_sim.app (MissionOptions, checked there before anything starts).
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uav_msgs_py.topics import CLOCK_NODE, LEADER_NODE, RECORDER_NODE, VIEW_NODE
from uav_sim.config.options import Discovery, MissionOptions, Mode, Role, Transport
from uav_sim.config.scenario import ConfigError, Scenario, dump_scenario
from uav_sim.ros.launch.layout import ALL_IN_ONE, WORKER_MEMORY_MB, check_capacity, node_groups, reserved_domain
from uav_sim.ros.launch.protocol import Command, Event, WorkerArgs, ros_environment, run_directory, write_params
from uav_sim.ros.launch.rejoin import Rejoins
from uav_sim.ros.launch.workers import (
    Worker,
    kill_group,
    log_tail,
    not_done,
    short_topics,
    start_discovery_server,
    start_worker,
    stop_process,
    stop_workers,
    terminate_workers,
)

if TYPE_CHECKING:
    from uav_sim.core.faults import Fault

# re-exported: callers place nodes and check a machine through this module too
__all__ = ["ALL_IN_ONE", "WORKER_MEMORY_MB", "Mission", "MissionError", "MissionStopped", "check_capacity",
           "node_groups", "run_directory", "run_mission", "write_params"]

READY_TIMEOUT_S = 120.0  # discovery of every endpoint (slow on a loaded 2-core machine) ...
READY_S_PER_PROCESS = 4.0  # ... and longer with more processes: every participant meets every other
STALL_TIMEOUT_S = 60.0  # no event from any worker for this long = the mission is stuck


def ready_timeout(n_processes: int) -> float:
    """Seconds to wait for every endpoint to match, for a mission of n_processes workers."""
    return max(READY_TIMEOUT_S, READY_S_PER_PROCESS * n_processes)


class MissionError(RuntimeError):
    """The mission could not run to the end (a node failed, stalled or was interrupted)."""


class MissionStopped(MissionError):
    """The mission was stopped on request before its end (Mission's cancel event)."""


class Mission:
    """One distributed run: processes, their events, and a guaranteed clean-up.

    options: checked by uav_sim.app (nodes_per_process resolved to K or all, bag set, domain
    reserved); faults and part: what the checks made of options.faults / only / roles.
    cancel: set from another thread to stop the mission (run() then raises MissionStopped).
    """

    def __init__(self, s: Scenario, options: MissionOptions, *, faults: Sequence[Fault] = (),
                 part: set[str] | None = None, cancel: threading.Event | None = None):
        o = options
        self.s, self.options, self.mode, self.bag = s, o, Mode(o.mode), Path(o.bag)
        self.run_dir = run_directory(self.bag)
        per = o.nodes_per_process
        self.nodes_per_process = ALL_IN_ONE if per == ALL_IN_ONE else max(1, int(per))  # app.check resolves auto
        self.domain = o.domain if o.domain is not None else 0
        self.part = part  # None: the whole mission here; else the node names of this host's part
        self.faults, self.cancel = list(faults), cancel
        # the launch may change these three: lossy links need UDP found over the subnet, and
        # with more than one process every topic goes through DDS anyway
        self.discovery, self.transport, self.intra_process = o.discovery, o.transport, o.intra_process
        if o.loss_pct is not None:
            self.discovery, self.transport = Discovery.SUBNET, Transport.UDP
        # a respawn: a killed UAV node is started again and publishes from kill step + this
        self.rejoins = {f.node: f.step + int(round(o.respawn_after_s / s.dt)) for f in self.faults
                        if f.kind == "kill"} if o.respawn else {}
        self.start_at: float | None = None
        self.net = None
        self.fault_log: list[dict[str, Any]] = []
        self.rejoining = Rejoins(self.fault_log.append)
        self.server: subprocess.Popen | None = None
        self.coordinator = None
        self.recording: dict[str, int] = {}  # the recorder's latest counts while it is incomplete
        self.workers: list[Worker] = []
        self.events: queue.Queue = queue.Queue()
        self.timing: dict[str, float] = {}
        self.killed_in_teardown: list[str] = []  # workers killed after every report was in (stop)
        self.info: dict[str, Any] = {}

    # --- set-up -----------------------------------------------------------------------------
    def prepare(self) -> Path:
        if self.bag.exists() and (self.part is None or RECORDER_NODE in self.part):
            raise ConfigError("--bag", "", f"{self.bag} exists already; choose a new bag directory")
        (self.run_dir / "logs").mkdir(parents=True, exist_ok=True)
        dump_scenario(self.s, self.run_dir / "scenario.yaml")
        o = self.options
        return write_params(self.s, self.run_dir, self.mode, self.bag, o.bag_split_s, o.node_timeout_s,
                            o.delay_ms, self.rejoins, o.namespace)

    def spawn(self, params: Path) -> None:
        o = self.options
        env = ros_environment(self.domain, self.discovery, o.discovery_server, self.transport,
                              lossy=o.loss_pct is not None)
        if o.start_discovery_server:
            self.server = start_discovery_server(o.discovery_server, self.run_dir / "logs" / "discovery_server.log")
        if self.part is not None:
            from uav_sim.core.plan import mission_plan
            from uav_sim.ros.launch.parts import PartCoordinator

            self.coordinator = PartCoordinator(self.domain, env, self.part,
                                               {p.name for p in mission_plan(self.s, self.mode)},
                                               namespace=self.options.namespace)
        self._env, self._params = env, params
        groups = node_groups(self.s, self.mode, self.nodes_per_process, self.part)
        if len(groups) > 1 or self.part is not None:
            # every topic then has a reader in another process (the recorder's, at least), which
            # makes a publish go to DDS anyway: nothing to hand over, only a check to pay for
            self.intra_process = False
        if o.loss_pct is not None:
            self._build_lossy_net(groups)
        for nodes in groups:
            self._start_worker(self._worker_args(nodes, **self._fault_args(nodes)))
        for node in self.rejoins:  # a respawn's warm standby: up and matched before the mission starts
            self._start_worker(self._worker_args([node], standby=True), suffix=" (standby)").standby_of = node
        self._write_info(self._run_info())

    def _build_lossy_net(self, groups: list[list[str]]) -> None:
        from uav_sim.ros.transport.netns import NamespaceNet

        try:
            self.net = NamespaceNet(f"uav{os.getpid() % 100000}")
            for nodes in groups:
                self.net.add_host(nodes[0], radio=any(n.startswith("uav_") or n == LEADER_NODE for n in nodes))
            self.net.set_loss(self.options.loss_pct)
        except subprocess.CalledProcessError as exc:
            raise MissionError(f"cannot build the lossy network: {' '.join(exc.cmd[:4])}: "
                               f"{(exc.stderr or '').strip()[:200]}") from None

    def _worker_args(self, nodes: list[str], **extra: Any) -> WorkerArgs:
        """A worker's command line; extra: its fault (kill_at, pause_at, pause_s) or rejoin_state."""
        return WorkerArgs(nodes=tuple(nodes), params_file=str(self._params), executor=self.options.executor,
                          intra_process=self.intra_process, rt_priority=self.options.rt_priority,
                          namespace=self.options.namespace, **extra)

    def _fault_args(self, nodes: list[str]) -> dict[str, Any]:
        """The fault injected into a worker's process: on a node that has it to itself."""
        for f in self.faults:
            if f.node in nodes:
                if len(nodes) > 1:
                    raise ConfigError("--fault", "", f"{f.node} shares its process with {len(nodes) - 1} other "
                                      "nodes; inject faults with --nodes-per-process 1")
                return {"kill_at": f.step} if f.kind == "kill" else {"pause_at": f.step, "pause_s": f.pause_s}
        return {}

    def _run_info(self) -> dict[str, Any]:
        o = self.options
        info = {"domain": self.domain, "mode": self.mode.value, "discovery": str(self.discovery),
                "bag": str(self.bag), "executor": o.executor.value,
                "intra_process": "on" if self.intra_process else "off", "namespace": o.namespace or "/",
                "pids": {w.name: w.proc.pid for w in self.workers},
                "nodes": {w.name: w.nodes for w in self.workers}, "variant": o.variant, "config": str(o.config)}
        if self.part is not None:
            info["part"] = sorted(self.part)
        if o.discovery_server:
            info["discovery_server"] = o.discovery_server
        if self.net is not None:
            info["namespaces"] = dict(self.net.hosts)
        if self.server is not None:
            info["pids"]["discovery_server"] = self.server.pid
        return info

    def _start_worker(self, args: WorkerArgs, suffix: str = "") -> Worker:
        nodes = list(args.nodes)
        log = self.run_dir / "logs" / f"{nodes[0]}{suffix.replace(' ', '_')}.log"
        cmd = args.command()
        if self.net is not None:
            cmd = self.net.wrap(nodes[0], cmd)
        w = start_worker(nodes, cmd, self._env, log, self.events, suffix)
        self.workers.append(w)
        return w

    def _took_over(self, w: Worker, event: dict) -> None:
        """A standby took over its killed UAV. lockstep: the clock goes on at once (launch.rejoin):
        the standby's endpoints matched everyone's before the mission started."""
        node = w.respawn_of = event["node"]
        self.fault_log.append({"fault": "respawn", "worker": w.name, "nodes": [node], "wall": time.time(),
                               "state_step": event["step"], "rejoin_step": self.rejoins[node]})
        clock = self._worker_of(CLOCK_NODE)
        if clock is not None:
            self.rejoining.newcomer(w, clock)

    def _write_info(self, info: dict[str, Any]) -> None:
        self.info = info
        tmp = self.run_dir / "run.json.tmp"
        tmp.write_text(json.dumps(info, indent=2))
        tmp.replace(self.run_dir / "run.json")  # readers never see a half-written file

    def _wait(self, predicate: Callable[[], bool], timeout: float, what: str | Callable[[], str],
              progress: Callable[[], int] | None = None) -> None:
        """Handle events until predicate() holds; MissionError after `timeout`, which `progress`
        (a count that grows while the mission moves) pushes back to STALL_TIMEOUT_S after its last rise."""
        start = time.monotonic()
        deadline, seen = start + timeout, progress() if progress is not None else 0
        while not predicate():
            if self.cancel is not None and self.cancel.is_set():
                raise MissionStopped(f"stopped while waiting for {what() if callable(what) else what}")
            if progress is not None and progress() > seen:
                seen, deadline = progress(), max(deadline, time.monotonic() + STALL_TIMEOUT_S)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                waited = time.monotonic() - start
                raise MissionError(f"timed out after {waited:.0f} s waiting for {what() if callable(what) else what}")
            if self.coordinator is not None:
                self.coordinator.poll(0.02)
            try:
                worker, event = self.events.get(timeout=min(remaining, 0.05 if self.coordinator else 1.0))
            except queue.Empty:
                continue
            self._handle(worker, event)

    def _handle(self, w: Worker, event: dict) -> None:
        kind = event.get("event")
        if kind == Event.READY:
            w.ready = True
        elif kind == Event.TOOK_OVER:
            self._took_over(w, event)
        elif kind == Event.DONE:
            w.done = True
        elif kind == Event.RECORDED:
            w.recorded = True
        elif kind == Event.REPORT:
            w.reports.append(event)
        elif kind == Event.RECORDING:
            self.recording = event.get("counts", {})
        elif kind == Event.PAUSING:  # an injected pause: resume the process after its length
            seconds = float(event.get("seconds", 1.0))
            self.fault_log.append({"fault": "pause", "worker": w.name, "wall": time.time(), "seconds": seconds})
            threading.Timer(seconds, lambda p=w.proc: kill_group(p, signal.SIGCONT)).start()
        elif kind == Event.ERROR:
            w.errors.append(event.get("message", "unknown error"))
            raise MissionError(f"worker {w.name} failed: {w.errors[-1]} (log: {w.log})")
        elif kind == Event.EXIT:
            self._on_exit(w)

    def _on_exit(self, w: Worker) -> None:
        """A worker's stdout closed: the injected kill (the mission goes on), or a failure."""
        code = w.proc.wait()
        if code == -signal.SIGKILL and w.respawn_of is None and w.standby_of is None and any(
                f.kind == "kill" and f.node in w.nodes for f in self.faults):
            w.faulted = True
            self.fault_log.append({"fault": "kill", "worker": w.name, "nodes": w.nodes, "wall": time.time()})
            told = {id(x): x for x in map(self._worker_of, (RECORDER_NODE, CLOCK_NODE)) if x and not x.faulted}
            for x in told.values():  # the recorder stops waiting, the clock drops them now
                x.send(Command.LOST, *w.nodes)
            for standby in (s for s in self.workers if s.standby_of in w.nodes and s.respawn_of is None):
                kill = next(f for f in self.faults if f.kind == "kill" and f.node == standby.standby_of)
                standby.send(Command.TAKEOVER, kill.step - 1)  # a respawn: from the state before the kill
            return
        if not (w.done or w.recorded) or code != 0:
            tail = log_tail(w.log)
            raise MissionError(f"worker {w.name} exited with code {code} before the end"
                               + (f": {tail}" if tail else f" (log: {w.log})"))

    def _mission_workers(self) -> list[Worker]:
        """Workers that step the mission (a worker of every node, all in one process, too)."""
        return [w for w in self.workers if set(w.nodes) - {RECORDER_NODE, VIEW_NODE} and not w.faulted]

    def _worker_of(self, node: str) -> Worker | None:
        return next((w for w in self.workers if node in w.nodes), None)

    # --- run --------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Start every worker, step the mission to its end, wait for the bag; the reports."""
        t0 = time.monotonic()
        check_capacity(len(node_groups(self.s, self.mode, self.nodes_per_process, self.part)) + len(self.rejoins))
        self.spawn(self.prepare())
        self._wait(lambda: all(w.ready for w in self.workers), ready_timeout(len(self.workers)),
                   "every endpoint to match")
        start_at = self._parts_ready() if self.coordinator is not None else \
            time.time() + (0.3 if self.mode == Mode.REALTIME else 0.0)
        self.timing["startup_s"] = time.monotonic() - t0
        self.start_at = start_at
        for w in self.workers:
            w.send(Command.START, start_at)
        self._write_info({**self.info, "started_at": start_at})
        t1 = time.monotonic()
        # stuck: slower than 0.1x real time, unless the recorder still takes new messages (lockstep
        # under heavy loss repairs every step and runs slower than that); then 60 s without any
        limit = STALL_TIMEOUT_S + 10.0 * self.s.duration
        self._wait(lambda: all(w.done for w in self._mission_workers()), limit,
                   lambda: f"the mission (not done: {not_done(self._mission_workers())})",
                   progress=lambda: sum(self.recording.values()))
        self.timing["mission_wall_s"] = time.monotonic() - t1
        self._wait_for_recorder()
        self.killed_in_teardown, errors = stop_workers(self.workers, self.events)  # STOP, reports, exits
        if errors:
            raise MissionError("; ".join(errors))
        return self._reports()

    def _parts_ready(self) -> float:
        """A partial run: wait for the other parts, then start together; the start time."""
        coord = self.coordinator
        coord.announce("ready")

        def parts_ready() -> bool:
            if dup := coord.duplicates():
                raise MissionError("nodes run in two parts: " + ", ".join(
                    f"{n} (also in {', '.join(p)})" for n, p in sorted(dup.items())))
            return coord.all_ready()

        self._wait(parts_ready, READY_TIMEOUT_S, "the other parts of the mission")
        return coord.start_at() if self.mode == Mode.REALTIME else time.time()

    def _wait_for_recorder(self) -> None:
        rec, coord = self._worker_of(RECORDER_NODE), self.coordinator
        if rec is not None:
            try:
                self._wait(lambda: rec.recorded, STALL_TIMEOUT_S, "the recorder to hold every message")
            except MissionStopped:
                raise
            except MissionError as exc:
                raise MissionError(f"{exc}; {short_topics(self.recording, self.s)}") from None
            if coord is not None:
                coord.announce("recorded")
                coord.poll(0.2)  # let the announcement leave before this part stops
        else:  # keep this part's publishers alive until the recorder (elsewhere) has everything
            self._wait(coord.recorded, STALL_TIMEOUT_S, "the part with the recorder to hold every message")

    def close_extras(self) -> None:
        """The coordinator node, a discovery server and the namespaces this run started."""
        if self.net is not None:
            self.net.close()
            self.net = None
        if self.coordinator is not None:
            with contextlib.suppress(Exception):
                self.coordinator.close()
            self.coordinator = None
        if self.server is not None:
            stop_process(self.server)

    def _reports(self) -> dict[str, Any]:
        from uav_sim.analysis import latency

        reports = [r for w in self.workers for r in w.reports]
        pooled = latency.pair(reports)  # realtime: publish and receive logs -> input latency
        if wall := next((r.get("stepping_wall_s") for r in reports if r.get("role") == Role.CLOCK), None):
            self.timing["stepping_wall_s"] = wall
        out = {"reports": reports, "timing": dict(self.timing), "faults": list(self.fault_log)}
        if self.killed_in_teardown:
            out["killed_in_teardown"] = self.killed_in_teardown
        if pooled:
            out["latency_ms"] = pooled
        if self.net is not None:
            out["loss"] = {"percent": self.options.loss_pct, **self.net.counters()}
        return out


def run_mission(s: Scenario, options: MissionOptions, *, faults: Sequence[Fault] = (),
                part: set[str] | None = None, cancel: threading.Event | None = None) -> dict[str, Any]:
    """Run one distributed mission on options.domain (None: a free one); clean up every
    process whatever happens. Returns the reports, timing, fault events, domain and run_dir."""
    in_main = threading.current_thread() is threading.main_thread()
    with reserved_domain(options.domain, MissionError) as d:
        m = Mission(s, options.replace(domain=d), faults=faults, part=part, cancel=cancel)
        if in_main:  # SIGTERM stops the mission like Ctrl-C (signal handlers live in the main thread)
            previous = signal.getsignal(signal.SIGTERM)
            signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
        try:
            out = m.run()
        except BaseException:  # SIGTERM (recorders close their bag), then SIGKILL
            terminate_workers(m.workers)
            raise
        finally:
            m.close_extras()
            if in_main:
                signal.signal(signal.SIGTERM, previous)
        out["domain"] = d
        out["run_dir"] = str(m.run_dir)
        return out
