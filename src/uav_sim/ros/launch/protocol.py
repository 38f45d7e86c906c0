"""What the orchestrator and its worker processes exchange, defined once for both sides.

- argv: `python -m uav_sim.ros.launch.worker --nodes ... --ros-args --params-file RUN_DIR/params.yaml`
  (WorkerArgs);
- the parameter file: one section per node, its scenario file, mode and identity (write_params);
- the environment: domain, discovery, transport (ros_environment);
- stdin, orchestrator -> worker, one command a line: START <t0 wall>, STOP, LOST <node...>,
  REJOINED <node...>, TAKEOVER <step> (Command);
- stdout, worker -> orchestrator, one JSON object a line with an "event" key (Event).

Pure Python: no rclpy here, so both sides and the tests import it cheaply.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uav_sim.config.options import Discovery, Executor, Mode, Role, Transport

if TYPE_CHECKING:
    from uav_sim.config.scenario import Scenario

WORKER_MODULE = "uav_sim.ros.launch.worker"
PROFILE_ENV = "UAV_FORMATION_PROFILE"  # a directory: every worker writes its cProfile stats there
POLL_S = 0.02  # the worker's poll timer: readiness, start, completion, stop
STOP_TIMEOUT_S = 15.0  # after STOP, the orchestrator kills a worker still running this long after
STOP_STACKS_AFTER_S = 10.0  # ... and a worker whose stop is not over by then writes its stacks to its log
TEARDOWN_S = 5.0  # after its reports, a worker's tear-down gets this long before the process ends anyway


class Event(str, Enum):
    """A worker's stdout line: {"event": <value>, ...fields}."""

    READY = "ready"  # every publisher of its nodes matched its planned subscribers (nodes)
    DONE = "done"  # its mission nodes published the last step (nodes)
    RECORDING = "recording"  # once a second while a recorder misses messages (counts)
    RECORDED = "recorded"  # its recorder holds every message (counts)
    TOOK_OVER = "took_over"  # a respawn's standby took over its killed UAV (node, step: of the state it resumes)
    PAUSING = "pausing"  # an injected pause: resume the process after `seconds`
    REPORT = "report"  # one per node at the end (the node's report, process figures)
    REPORTED = "reported"  # every report is out and the bag is closed
    ERROR = "error"  # message (one line), trace (to the log)
    EXIT = "exit"  # never sent: the orchestrator's own, when a worker's stdout closes


class Command(str, Enum):
    """An orchestrator's stdin line to a worker: the command, then its space-separated arguments."""

    START = "START"  # START <t0>: realtime nodes take their first step at that time.time()
    STOP = "STOP"  # report and exit (SIGINT and SIGTERM act alike)
    LOST = "LOST"  # LOST <node...>: dead nodes a recorder stops waiting for
    REJOINED = "REJOINED"  # REJOINED <node...>: respawned nodes that are up (the clock may go on)
    TAKEOVER = "TAKEOVER"  # TAKEOVER <step>: a standby's UAV was killed; resume from its state of that step


def event_line(event: Event, **fields: Any) -> str:
    """One stdout line of a worker (without the newline)."""
    return json.dumps({"event": event.value, **fields})


def parse_event(line: str) -> dict[str, Any] | None:
    """A worker's stdout line as its event dict; None for anything else (a stray print)."""
    line = line.strip()
    if not line:
        return None
    try:
        event = json.loads(line)
    except json.JSONDecodeError:
        return None
    return event if isinstance(event, dict) else None


def command_line(command: Command, *args: object) -> str:
    """One stdin line to a worker (without the newline); START's time with 6 decimals."""
    if command is Command.START:
        return f"START {float(args[0]):.6f}"
    return " ".join([command.value, *(str(a) for a in args)])


def parse_command(line: str) -> tuple[Command, list[str]] | None:
    """A stdin line as (command, arguments); None for an empty or unknown line."""
    parts = line.split()
    if not parts or parts[0] not in Command._value2member_map_:
        return None
    return Command(parts[0]), parts[1:]


@dataclass(frozen=True)
class WorkerArgs:
    """A worker's command line: its nodes and how to run them (faults and a respawn included)."""

    nodes: tuple[str, ...]
    params_file: str | None = None  # --ros-args --params-file: every node's parameters
    executor: Executor = Executor.SINGLE
    intra_process: bool = True
    rt_priority: int | None = None  # SCHED_FIFO at this priority (the launcher checked it)
    kill_at: int | None = None  # fault: SIGKILL this process before computing this step
    pause_at: int | None = None  # fault: SIGSTOP this process before this step ...
    pause_s: float = 1.0  # ... for this long (the orchestrator resumes it)
    standby: bool = False  # respawn: a warm standby of its one UAV node (ros.nodes.standby), until TAKEOVER
    namespace: str | None = None  # every node's namespace (--ros-args -r __ns:=NS)

    def argv(self) -> list[str]:
        """The arguments after `python -m uav_sim.ros.launch.worker`."""
        out = ["--nodes", ",".join(self.nodes), "--executor", Executor(self.executor).value,
               "--intra-process", "on" if self.intra_process else "off"]
        if self.rt_priority:
            out += ["--rt-priority", str(self.rt_priority)]
        if self.kill_at is not None:
            out += ["--kill-at", str(self.kill_at)]
        if self.pause_at is not None:
            out += ["--pause-at", str(self.pause_at), "--pause-s", str(self.pause_s)]
        if self.standby:
            out += ["--standby"]
        ros = [] if self.params_file is None else ["--params-file", self.params_file]
        if self.namespace:
            ros += ["-r", f"__ns:={self.namespace}"]
        return out + (["--ros-args", *ros] if ros else [])

    def command(self) -> list[str]:
        """The whole command line of the worker process."""
        return [sys.executable, "-m", WORKER_MODULE, *self.argv()]

    @classmethod
    def parse(cls, argv: list[str]) -> tuple[WorkerArgs, list[str]]:
        """(WorkerArgs, the ROS arguments from --ros-args on, for rclpy.init)."""
        ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
        args = _parser().parse_args(argv[: len(argv) - len(ros_args)])
        params = ros_args[ros_args.index("--params-file") + 1] if "--params-file" in ros_args[:-1] else None
        ns = next((a.split(":=", 1)[1] for a in ros_args if a.startswith("__ns:=")), None)
        return cls(nodes=tuple(n for n in args.nodes.split(",") if n), params_file=params,
                   executor=Executor(args.executor), intra_process=args.intra_process == "on",
                   rt_priority=args.rt_priority, kill_at=args.kill_at, pause_at=args.pause_at,
                   pause_s=args.pause_s, standby=args.standby, namespace=ns), ros_args


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=WORKER_MODULE)
    ap.add_argument("--nodes", required=True, help="comma-separated node names")
    ap.add_argument("--executor", choices=[e.value for e in Executor], default=Executor.SINGLE.value)
    ap.add_argument("--kill-at", type=int, help="fault: SIGKILL this process before computing this step")
    ap.add_argument("--pause-at", type=int, help="fault: SIGSTOP this process before this step ...")
    ap.add_argument("--pause-s", type=float, default=1.0, help="... for this long (the orchestrator resumes it)")
    ap.add_argument("--standby", action="store_true", help="respawn: stand by for the one UAV node, until TAKEOVER")
    ap.add_argument("--rt-priority", type=int, help="run under SCHED_FIFO at this priority (the CLI checked it)")
    ap.add_argument("--intra-process", choices=("on", "off"), default="on",
                    help="hand messages between this process's nodes over directly (transport.intra_process)")
    return ap


def run_directory(bag: str | Path) -> Path:
    """The run directory beside a bag: runs/x -> runs/x.run (params.yaml, run.json, logs/, result.json)."""
    bag = Path(bag)
    return bag.with_name(bag.name + ".run")


def write_params(s: Scenario, run_dir: Path, mode: Mode, bag: Path, split_s: float = 2.0,
                 node_timeout_s: float = 2.0, delay_ms: float = 0.0, rejoins: dict[str, int] | None = None,
                 namespace: str | None = None) -> Path:
    """ROS 2 parameter file with one section per node, by its full name under `namespace`
    (rejoins: node -> its respawn step)."""
    import yaml

    from uav_sim.core.plan import mission_plan

    common = {"scenario_file": str((run_dir / "scenario.yaml").resolve()), "mode": Mode(mode).value}
    params: dict[str, Any] = {}
    for node in mission_plan(s, mode):
        p = dict(common)
        if node.role == Role.UAV:
            p["uav_id"] = node.uav + 1
            nb = [int(j) + 1 for j in s.graph.adjacency[node.uav].nonzero()[0]]
            if nb:
                p["neighbours"] = nb
        if node.role == Role.CLOCK:
            p["node_timeout_s"] = float(node_timeout_s)
        if node.role in (Role.UAV, Role.LEADER) and delay_ms:
            p["receive_delay_ms"] = float(delay_ms)
        if node.role in (Role.UAV, Role.LEADER, Role.CLOCK, Role.RECORDER) and rejoins:
            p["rejoins"] = [f"{n}:{k}" for n, k in sorted(rejoins.items())]
        if node.role == Role.RECORDER:
            p["bag"] = str(bag.resolve())
            p["split_s"] = float(split_s)
        params[f"{namespace or ''}/{node.name}"] = {"ros__parameters": p}
    path = run_dir / "params.yaml"
    path.write_text(yaml.safe_dump(params, sort_keys=False))
    return path


def ros_environment(domain: int, discovery: Discovery | str, discovery_server: str | None = None,
                    transport: Transport | str = Transport.DEFAULT, lossy: bool = False) -> dict[str, str]:
    """Environment of every mission process: domain, discovery range or server, transport;
    lossy: the Fast DDS profile of lossy links (lost samples repaired in tens of ms, where the
    default heartbeat takes 3 s)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST" if discovery == Discovery.LOCALHOST else "SUBNET"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("ROS_DISCOVERY_SERVER", None)
    if discovery_server:
        env["ROS_DISCOVERY_SERVER"] = discovery_server
    if transport == Transport.UDP:  # no shared memory: every message crosses the (possibly lossy) network
        env["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    if lossy:
        from importlib.resources import files

        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(files("uav_sim.ros.transport") / "data" / "fastdds_lossy_radio.xml")
    return env
