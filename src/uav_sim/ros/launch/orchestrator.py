"""Orchestrator: start the mission's worker processes, run it, stop everything, score the bag.

Layout on disk for `--bag runs/x`:
  runs/x/        the rosbag2 bag (metadata.yaml, x.mcap, scenario.yaml)
  runs/x.run/    the run directory: scenario.yaml, params.yaml (ROS parameter file of every
                 node), run.json (domain id, processes, mode), logs/<worker>.log, result.json
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import yaml

from uav_msgs_py.topics import CLOCK_NODE, LEADER_NODE, RECORDER_NODE, VIEW_NODE, expected_sender, uav_name, uav_topic
from uav_sim.analysis import latency
from uav_sim.config.scenario import ConfigError, Scenario, dump_scenario
from uav_sim.core.plan import mission_plan

WORKER_MEMORY_MB = 100.0  # proportional set size of one worker process (measured: 92-104 MB)
READY_TIMEOUT_S = 120.0  # discovery of every endpoint (slow on a loaded 2-core machine) ...
READY_S_PER_PROCESS = 4.0  # ... and longer with more processes: every participant meets every other
STALL_TIMEOUT_S = 60.0  # no event from any worker for this long = the mission is stuck
STOP_TIMEOUT_S = 15.0


def ready_timeout(n_processes: int) -> float:
    """Seconds to wait for every endpoint to match, for a mission of n_processes workers."""
    return max(READY_TIMEOUT_S, READY_S_PER_PROCESS * n_processes)


class MissionError(RuntimeError):
    """The mission could not run to the end (a node failed, stalled or was interrupted)."""


@dataclass
class Worker:
    name: str
    nodes: list[str]
    proc: subprocess.Popen
    events: queue.Queue = field(default_factory=queue.Queue)
    log: Path | None = None
    ready: bool = False
    done: bool = False
    recorded: bool = False
    faulted: bool = False  # killed by an injected fault: its exit is expected
    respawn_of: str | None = None  # --respawn: the killed node this process restarts
    reports: list[dict] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    reported: bool = False  # it sent every report and closed its bag (its tear-down is all that is left)

    def send(self, line: str) -> None:
        with contextlib.suppress(BrokenPipeError, OSError, ValueError):
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()


def check_capacity(processes: int, available_mb: float | None = None, max_processes: int | None = None) -> None:
    """Refuse, before anything starts, a mission this machine cannot hold (ConfigError).

    available_mb / max_processes default to /proc/meminfo's MemAvailable and RLIMIT_NPROC.
    """
    import resource

    if available_mb is None:
        try:
            meminfo = Path("/proc/meminfo").read_text().split("\n")
            available_mb = next(float(x.split()[1]) / 1024 for x in meminfo if x.startswith("MemAvailable:"))
        except (OSError, StopIteration, ValueError, IndexError):
            available_mb = float("inf")
    need = processes * WORKER_MEMORY_MB
    if need > 0.9 * available_mb:
        raise ConfigError("scenario", "", f"{processes} worker processes need about {need:.0f} MB, "
                          f"{available_mb:.0f} MB are available; pack UAV nodes with --nodes-per-process K")
    if max_processes is None:
        soft = resource.getrlimit(resource.RLIMIT_NPROC)[0]
        max_processes = None if soft == resource.RLIM_INFINITY else int(soft)
    if max_processes is not None and processes + 16 > max_processes:
        raise ConfigError("scenario", "", f"{processes} worker processes exceed the process limit "
                          f"({max_processes}, ulimit -u); pack UAV nodes with --nodes-per-process K")


def run_directory(bag: Path) -> Path:
    return bag.with_name(bag.name + ".run")


ALL_IN_ONE = "all"  # --nodes-per-process all: every node of the mission in one process


def node_groups(s: Scenario, mode: str, nodes_per_process: int | str,
                part: set[str] | None = None) -> list[list[str]]:
    """UAV nodes packed K per process; the leader and the clock each in their own; the
    recorder with the formation view (the two observers). "all": every node in one process
    (Fast DDS then delivers in-process, without a transport or a thread hand-over: the
    fastest lockstep layout). part: only these nodes."""
    uavs = [u for u in (uav_name(i) for i in range(s.n)) if part is None or u in part]
    per = (len(uavs) or 1) if nodes_per_process == ALL_IN_ONE else int(nodes_per_process)
    groups = [uavs[i:i + per] for i in range(0, len(uavs), per)]
    groups.append([LEADER_NODE])
    if mode == "lockstep":
        groups.append([CLOCK_NODE])
    groups.append([RECORDER_NODE, VIEW_NODE])
    if nodes_per_process == ALL_IN_ONE:
        groups = [[n for g in groups for n in g]]
    return [g for g in ([n for n in grp if part is None or n in part] for grp in groups) if g]


def write_params(s: Scenario, run_dir: Path, mode: str, bag: Path, split_s: float = 2.0,
                 node_timeout_s: float = 2.0, delay_ms: float = 0.0, rejoins: dict[str, int] | None = None) -> Path:
    """ROS 2 parameter file with one section per node (rejoins: node -> its respawn step)."""
    scenario_file = str((run_dir / "scenario.yaml").resolve())
    common = {"scenario_file": scenario_file, "mode": mode}
    params: dict[str, Any] = {}
    for node in mission_plan(s, mode):
        p = dict(common)
        if node.role == "uav":
            p["uav_id"] = node.uav + 1
            nb = [int(j) + 1 for j in s.graph.adjacency[node.uav].nonzero()[0]]
            if nb:
                p["neighbours"] = nb
        if node.role == "clock":
            p["node_timeout_s"] = float(node_timeout_s)
        if node.role in ("uav", "leader") and delay_ms:
            p["receive_delay_ms"] = float(delay_ms)
        if node.role in ("uav", "leader", "clock") and rejoins:
            p["rejoins"] = [f"{n}:{k}" for n, k in sorted(rejoins.items())]
        if node.role == "recorder":
            p["bag"] = str(bag.resolve())
            p["split_s"] = float(split_s)
        params[f"/{node.name}"] = {"ros__parameters": p}
    path = run_dir / "params.yaml"
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    return path


def ros_environment(domain: int, discovery: str, discovery_server: str | None = None,
                    transport: str = "default") -> dict[str, str]:
    """Environment of every mission process: domain, discovery range or server, transport."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST" if discovery == "localhost" else "SUBNET"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("ROS_DISCOVERY_SERVER", None)
    if discovery_server:
        env["ROS_DISCOVERY_SERVER"] = discovery_server
    if transport == "udp":  # no shared memory: every message crosses the (possibly lossy) network
        env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def discovery_server_command(address: str) -> tuple[list[str], dict[str, str]]:
    """Command and environment of the Fast DDS discovery server shipped in the wheels."""
    import shutil
    import sysconfig

    host, _, port = address.rpartition(":")
    exe = Path(sys.prefix) / "bin" / "fast-discovery-server"
    if not exe.exists():
        found = shutil.which("fast-discovery-server")
        if not found:
            raise ConfigError("--start-discovery-server", "", "the fast-discovery-server binary is not installed")
        exe = Path(found)
    env = dict(os.environ)
    libs = [str(Path(sys.prefix) / "lib"), str(Path(sysconfig.get_paths()["purelib"]) / "ros_fastrtps.libs")]
    env["LD_LIBRARY_PATH"] = os.pathsep.join(libs + [p for p in [env.get("LD_LIBRARY_PATH")] if p])
    return [str(exe), "-i", "0", "-l", host or "0.0.0.0", "-p", port], env


@contextlib.contextmanager
def reserved_domain(domain: int | None) -> Iterator[int]:
    """The given ROS_DOMAIN_ID, or a free one held for the duration (domain_coordinator)."""
    if domain is not None:
        yield domain
        return
    from domain_coordinator import domain_id

    with domain_id() as d:
        try:
            yield d
        except OSError as exc:  # domain_id's generator would take it for a busy port and yield again
            raise MissionError(f"{type(exc).__name__}: {exc}") from exc


def _pump(worker: Worker, sink: queue.Queue) -> None:
    for line in worker.proc.stdout:
        line = line.strip()
        if not line:
            continue
        try:
            event = json.loads(line)
        except json.JSONDecodeError:
            continue
        sink.put((worker, event))
    sink.put((worker, {"event": "exit"}))


class Mission:
    """One distributed run: processes, their events, and a guaranteed clean-up."""

    def __init__(self, s: Scenario, mode: str, bag: Path, *, nodes_per_process: int | str = 1,
                 domain: int = 0, discovery: str = "localhost", executor: str = "events",
                 extra_info: dict | None = None, part: set[str] | None = None,
                 discovery_server: str | None = None, start_discovery_server: bool = False,
                 transport: str = "default", split_s: float = 2.0, faults: list | None = None,
                 node_timeout_s: float = 2.0, delay_ms: float = 0.0, respawn_after_s: float | None = None,
                 loss_pct: int | None = None, rt_priority: int | None = None, intra_process: str = "on"):
        self.s, self.mode, self.bag = s, mode, bag
        self.intra_process = intra_process  # on: with every node in one process, they hand messages over directly
        self.rt_priority = rt_priority  # SCHED_FIFO priority of the worker processes (None: the default policy)
        self.run_dir = run_directory(bag)
        self.nodes_per_process = nodes_per_process if nodes_per_process == ALL_IN_ONE else max(1, nodes_per_process)
        self.domain, self.discovery, self.executor = domain, discovery, executor
        self.part = part  # None: the whole mission here; else the node names of this host's part
        self.discovery_server, self.start_server, self.transport = discovery_server, start_discovery_server, transport
        self.split_s = split_s
        self.faults = list(faults or [])
        self.node_timeout_s = node_timeout_s
        self.delay_ms = delay_ms
        # --respawn: a killed UAV node is started again and publishes from kill step + this
        self.rejoins = {f.node: f.step + int(round(respawn_after_s / s.dt)) for f in self.faults
                        if f.kind == "kill"} if respawn_after_s is not None else {}
        self.start_at: float | None = None
        self.loss_pct, self.net = loss_pct, None
        if loss_pct is not None:  # lossy links between namespaces: UDP only, found over the subnet
            self.transport, self.discovery = "udp", "subnet"
        self.fault_log: list[dict[str, Any]] = []
        self.server: subprocess.Popen | None = None
        self.coordinator = None
        self.recording: dict[str, int] = {}  # the recorder's latest counts while it is incomplete
        self.workers: list[Worker] = []
        self.events: queue.Queue = queue.Queue()
        self.extra_info = extra_info or {}
        self.timing: dict[str, float] = {}
        self.killed_in_teardown: list[str] = []  # workers killed after every report was in (stop)

    # --- set-up -----------------------------------------------------------------------------
    def prepare(self) -> Path:
        if self.bag.exists() and (self.part is None or RECORDER_NODE in self.part):
            raise ConfigError("--bag", "", f"{self.bag} exists already; choose a new bag directory")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "logs").mkdir(exist_ok=True)
        dump_scenario(self.s, self.run_dir / "scenario.yaml")
        return write_params(self.s, self.run_dir, self.mode, self.bag, self.split_s, self.node_timeout_s,
                            self.delay_ms, self.rejoins)

    def spawn(self, params: Path) -> None:
        env = ros_environment(self.domain, self.discovery, self.discovery_server, self.transport)
        if self.loss_pct is not None:  # repair lost samples in tens of ms (the default heartbeat is 3 s)
            profile = files("uav_sim.ros.transport") / "data" / "fastdds_lossy_radio.xml"
            env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
        if self.start_server:
            cmd, server_env = discovery_server_command(self.discovery_server)
            with open(self.run_dir / "logs" / "discovery_server.log", "w") as log_file:
                self.server = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log_file, stderr=log_file,
                                               env=server_env, start_new_session=True)
        if self.part is not None:
            from uav_sim.core.plan import mission_plan
            from uav_sim.ros.launch.parts import PartCoordinator

            self.coordinator = PartCoordinator(self.domain, env, self.part,
                                               {p.name for p in mission_plan(self.s, self.mode)})
        self._env, self._params = env, params
        groups = node_groups(self.s, self.mode, self.nodes_per_process, self.part)
        if len(groups) > 1 or self.part is not None:
            # every topic then has a reader in another process (the recorder's, at least), which
            # makes a publish go to DDS anyway: nothing to hand over, only a check to pay for
            self.intra_process = "off"
        if self.loss_pct is not None:
            from uav_sim.ros.transport.netns import NamespaceNet

            try:
                self.net = NamespaceNet(f"uav{os.getpid() % 100000}")
                for nodes in groups:
                    self.net.add_host(nodes[0], radio=any(n.startswith("uav_") or n == LEADER_NODE for n in nodes))
                self.net.set_loss(self.loss_pct)
            except subprocess.CalledProcessError as exc:
                raise MissionError(f"cannot build the lossy network: {' '.join(exc.cmd[:4])}: "
                                   f"{(exc.stderr or '').strip()[:200]}") from None
        for nodes in groups:
            extra = []
            for f in self.faults:
                if f.node in nodes:
                    if len(nodes) > 1:
                        raise ConfigError("--fault", "", f"{f.node} shares its process with {len(nodes) - 1} other "
                                          "nodes; inject faults with --nodes-per-process 1")
                    extra += ["--kill-at", str(f.step)] if f.kind == "kill" else \
                        ["--pause-at", str(f.step), "--pause-s", str(f.pause_s)]
            self._start_worker(nodes, extra)
        info = {"domain": self.domain, "mode": self.mode, "discovery": self.discovery, "bag": str(self.bag),
                "executor": self.executor, "intra_process": self.intra_process,
                "pids": {w.name: w.proc.pid for w in self.workers},
                "nodes": {w.name: w.nodes for w in self.workers}, **self.extra_info}
        if self.part is not None:
            info["part"] = sorted(self.part)
        if self.discovery_server:
            info["discovery_server"] = self.discovery_server
        if self.net is not None:
            info["namespaces"] = dict(self.net.hosts)
        if self.server is not None:
            info["pids"]["discovery_server"] = self.server.pid
        self._write_info(info)

    def _start_worker(self, nodes: list[str], extra: list[str], suffix: str = "") -> Worker:
        name = ("+".join(nodes) if len(nodes) <= 3 else f"{nodes[0]}..{nodes[-1]}") + suffix
        log = self.run_dir / "logs" / f"{nodes[0]}{suffix.replace(' ', '_')}.log"
        rt = ["--rt-priority", str(self.rt_priority)] if self.rt_priority else []
        cmd = [sys.executable, "-m", "uav_sim.ros.launch.worker", "--nodes", ",".join(nodes),
               "--executor", self.executor,
               "--intra-process", self.intra_process, *rt, *extra, "--ros-args", "--params-file", str(self._params)]
        if self.net is not None:
            cmd = self.net.wrap(nodes[0], cmd)
        with open(log, "w") as log_file:
            proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log_file,
                                    text=True, env=self._env, start_new_session=True)
        w = Worker(name, nodes, proc, log=log)
        threading.Thread(target=_pump, args=(w, self.events), daemon=True).start()
        self.workers.append(w)
        return w

    def _respawn(self, node: str, event: dict) -> None:
        """The recorder's newest state of a killed UAV is in: start its node again from it."""
        if event.get("state") is None:
            raise MissionError(f"cannot respawn {node}: the recorder holds no state of it")
        path = self.run_dir / "respawn" / f"{node}.json"
        path.parent.mkdir(exist_ok=True)
        path.write_text(json.dumps({"node": node, "step": event["step"], "state": event["state"]}))
        w = self._start_worker([node], ["--rejoin-state", str(path)], suffix=" (respawned)")
        w.respawn_of = node
        self.fault_log.append({"fault": "respawn", "worker": w.name, "nodes": [node], "wall": time.time(),
                               "state_step": event["step"], "rejoin_step": self.rejoins[node]})
        self._write_info({**self.info, "pids": {**self.info["pids"], w.name: w.proc.pid}})

    def _rejoiner_ready(self, w: Worker) -> None:
        """A respawned node is up: start it, and (lockstep) let the clock go on a second later,
        so that its subscriptions are matched on the publishers' side too."""
        if self.start_at is not None:
            w.send(f"START {self.start_at:.6f}")
        clock = next((c for c in self.workers if CLOCK_NODE in c.nodes), None)
        if clock is not None:
            threading.Timer(1.0, lambda: clock.send(f"REJOINED {w.respawn_of}")).start()

    def _write_info(self, info: dict[str, Any]) -> None:
        self.info = info
        tmp = self.run_dir / "run.json.tmp"
        tmp.write_text(json.dumps(info, indent=2))
        tmp.replace(self.run_dir / "run.json")  # readers never see a half-written file

    # --- events -----------------------------------------------------------------------------
    def _wait(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise MissionError(f"timed out after {timeout:.0f} s waiting for {what}")
            if self.coordinator is not None:
                self.coordinator.poll(0.02)
            try:
                worker, event = self.events.get(timeout=min(remaining, 0.05 if self.coordinator else 1.0))
            except queue.Empty:
                continue
            self._handle(worker, event)

    def _handle(self, w: Worker, event: dict) -> None:
        kind = event.get("event")
        if kind == "ready":
            w.ready = True
            if w.respawn_of is not None:
                self._rejoiner_ready(w)
        elif kind == "last_state":
            node = expected_sender(event["topic"])
            self._respawn(node, event)
        elif kind == "done":
            w.done = True
        elif kind == "recorded":
            w.recorded = True
        elif kind == "report":
            w.reports.append(event)
        elif kind == "recording":
            self.recording = event.get("counts", {})
        elif kind == "pausing":  # an injected pause: resume the process after its length
            seconds = float(event.get("seconds", 1.0))
            self.fault_log.append({"fault": "pause", "worker": w.name, "wall": time.time(), "seconds": seconds})
            threading.Timer(seconds, lambda p=w.proc: _kill_group(p, signal.SIGCONT)).start()
        elif kind == "error":
            w.errors.append(event.get("message", "unknown error"))
            raise MissionError(f"worker {w.name} failed: {w.errors[-1]} (log: {w.log})")
        elif kind == "exit":
            code = w.proc.wait()
            if code == -signal.SIGKILL and w.respawn_of is None and any(
                    f.kind == "kill" and f.node in w.nodes for f in self.faults):
                w.faulted = True  # the injected kill: the mission goes on without it
                self.fault_log.append({"fault": "kill", "worker": w.name, "nodes": w.nodes, "wall": time.time()})
                rec = self._recorder()
                if rec is not None:
                    rec.send("LOST " + " ".join(w.nodes))
                    for node in w.nodes:
                        if node in self.rejoins:  # --respawn: first the state it was last seen in
                            kill = next(f for f in self.faults if f.kind == "kill" and f.node == node)
                            rec.send(f"LAST {uav_topic(int(node.split('_')[1]) - 1, 'state')} {kill.step - 1}")
                return
            if not (w.done or w.recorded) or code != 0:
                tail = _log_tail(w.log)
                raise MissionError(f"worker {w.name} exited with code {code} before the end"
                                   + (f": {tail}" if tail else f" (log: {w.log})"))

    def _mission_workers(self) -> list[Worker]:
        """Workers that step the mission (a worker of every node, --nodes-per-process all, too)."""
        return [w for w in self.workers if set(w.nodes) - {RECORDER_NODE, VIEW_NODE} and not w.faulted]

    def _recorder(self) -> Worker | None:
        return next((w for w in self.workers if RECORDER_NODE in w.nodes), None)

    # --- run --------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        t0 = time.monotonic()
        check_capacity(len(node_groups(self.s, self.mode, self.nodes_per_process, self.part)))
        params = self.prepare()
        self.spawn(params)
        self._wait(lambda: all(w.ready for w in self.workers), ready_timeout(len(self.workers)),
                   "every endpoint to match")
        start_at = time.time() + (0.3 if self.mode == "realtime" else 0.0)
        coord = self.coordinator
        if coord is not None:  # a partial run: wait for the other parts, start together
            coord.announce("ready")

            def parts_ready() -> bool:
                if dup := coord.duplicates():
                    raise MissionError("nodes run in two parts: " + ", ".join(
                        f"{n} (also in {', '.join(p)})" for n, p in sorted(dup.items())))
                return coord.all_ready()

            self._wait(parts_ready, READY_TIMEOUT_S, "the other parts of the mission")
            start_at = coord.start_at() if self.mode == "realtime" else time.time()
        self.timing["startup_s"] = time.monotonic() - t0
        self.start_at = start_at
        for w in self.workers:
            w.send(f"START {start_at:.6f}")
        self._write_info({**self.info, "started_at": start_at})
        t1 = time.monotonic()
        limit = STALL_TIMEOUT_S + 10.0 * self.s.duration  # lockstep slower than 0.1x real time = stuck
        self._wait(lambda: all(w.done for w in self._mission_workers()), limit, "the mission")
        self.timing["mission_wall_s"] = time.monotonic() - t1
        rec = self._recorder()
        if rec is not None:
            try:
                self._wait(lambda: rec.recorded, STALL_TIMEOUT_S, "the recorder to hold every message")
            except MissionError as exc:
                raise MissionError(f"{exc}; {self._short_topics()}") from None
            if coord is not None:
                coord.announce("recorded")
                coord.poll(0.2)  # let the announcement leave before this part stops
        else:  # keep this part's publishers alive until the recorder (elsewhere) has everything
            self._wait(coord.recorded, STALL_TIMEOUT_S, "the part with the recorder to hold every message")
        self.stop()
        return self._reports()

    def _short_topics(self) -> str:
        from uav_msgs_py.topics import expected_messages

        want = {t: expected_messages(t, self.s.steps, self.s.n) for t in self.recording}
        short = {t: c for t, c in self.recording.items() if c < want[t]}
        if not short:
            return "no count from the recorder"
        listed = ", ".join(f"{t} {c}/{want[t]}" for t, c in sorted(short.items())[:6])
        return f"short: {listed}" + (f" and {len(short) - 6} more topics" if len(short) > 6 else "")

    def close_extras(self) -> None:
        """The coordinator node, a discovery server and the namespaces this run started."""
        if self.net is not None:
            self.net.close()
            self.net = None
        if self.coordinator is not None:
            with contextlib.suppress(Exception):
                self.coordinator.close()
            self.coordinator = None
        if self.server is not None and self.server.poll() is None:
            _kill_group(self.server, signal.SIGTERM)
            try:
                self.server.wait(timeout=5)
            except subprocess.TimeoutExpired:
                _kill_group(self.server, signal.SIGKILL)
                self.server.wait()

    def stop(self) -> None:
        """STOP every worker, wait for their reports and exits; kill whatever is left."""
        for w in self.workers:
            if w.proc.poll() is None:
                w.send("STOP")
        deadline = time.monotonic() + STOP_TIMEOUT_S
        killed = []
        for w in self.workers:
            remaining = max(0.1, deadline - time.monotonic())
            try:
                w.proc.wait(timeout=remaining)
            except subprocess.TimeoutExpired:
                _kill_group(w.proc, signal.SIGKILL)
                w.proc.wait()
                killed.append(w)
        # collect the reports still queued, and any error a worker had while stopping (a bag
        # its recorder could not finish) or a worker that did not stop in time
        errors = []
        while True:
            try:
                worker, event = self.events.get_nowait()
            except queue.Empty:
                break
            if event.get("event") == "report":
                worker.reports.append(event)
            elif event.get("event") == "reported":
                worker.reported = True
            elif event.get("event") == "error":
                errors.append(f"worker {worker.name} failed while stopping: {event.get('message')} (log: {worker.log})")
        # one that had sent every report and closed its bag hung in rclpy's or Fast DDS's
        # tear-down (it exits by itself TEARDOWN_S after its reports): nothing is lost
        self.killed_in_teardown = [w.name for w in killed if w.reported]
        errors += [f"worker {w.name} did not stop within {STOP_TIMEOUT_S:.0f} s (killed; its stacks: {w.log})"
                   for w in killed if not w.reported]
        if errors:
            raise MissionError("; ".join(errors))

    def terminate(self) -> None:
        """Clean-up on failure or interrupt: SIGTERM (recorders close their bag), then SIGKILL."""
        for w in self.workers:
            if w.proc.poll() is None:
                w.send("STOP")
                _kill_group(w.proc, signal.SIGTERM)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for w in self.workers:
            try:
                w.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _kill_group(w.proc, signal.SIGKILL)
                w.proc.wait()
        for w in self.workers:
            _kill_group(w.proc, signal.SIGKILL)  # anything the worker itself started

    def _reports(self) -> dict[str, Any]:
        reports = [r for w in self.workers for r in w.reports]
        pooled = latency.pair(reports)  # realtime: publish and receive logs -> input latency
        clock = next((r for r in reports if r.get("role") == "clock"), None)
        if clock and clock.get("stepping_wall_s"):
            self.timing["stepping_wall_s"] = clock["stepping_wall_s"]
        out = {"reports": reports, "timing": dict(self.timing), "faults": list(self.fault_log)}
        if self.killed_in_teardown:
            out["killed_in_teardown"] = self.killed_in_teardown
        if pooled:
            out["latency_ms"] = pooled
        if self.net is not None:
            out["loss"] = {"percent": self.loss_pct, **self.net.counters()}
        return out


def _kill_group(proc: subprocess.Popen, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)


def _log_tail(log: Path | None) -> str:
    if not log or not log.exists():
        return ""
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1][:300] if lines else ""


def run_mission(s: Scenario, mode: str, bag: Path, **kwargs: Any) -> dict[str, Any]:
    """Run one distributed mission; clean up every process whatever happens."""
    domain = kwargs.pop("domain", None)
    with reserved_domain(domain) as d:
        m = Mission(s, mode, bag, domain=d, **kwargs)
        previous = signal.getsignal(signal.SIGTERM)
        signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
        try:
            out = m.run()
        except BaseException:
            m.terminate()
            raise
        finally:
            m.close_extras()
            signal.signal(signal.SIGTERM, previous)
        out["domain"] = d
        out["run_dir"] = str(m.run_dir)
        return out
