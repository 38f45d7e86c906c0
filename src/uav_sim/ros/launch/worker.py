"""Worker process: one or more mission nodes in one executor, driven over stdin/stdout.

    python -m uav_sim.ros.launch.worker --nodes uav_1,uav_2 [--executor single|events] \
        --ros-args --params-file RUN_DIR/params.yaml

Every node reads its parameters (scenario file, mode, identity) from the ROS parameter
file. The worker speaks the JSON lines of protocol.Event: "ready" once every publisher of
its nodes has matched all planned subscribers (no fixed sleeps), "done" when its mission
nodes published the last step, "recorded" when a recorder holds every message, and one
"report" per node at the end. It reads the commands of protocol.Command on stdin ("START
<t0_wall>": realtime, first step at that time.time(); "STOP"); SIGINT and SIGTERM act like
STOP, so a recorder always closes its bag.
"""

from __future__ import annotations

import faulthandler
import gc
import os
import signal
import sys
import threading
import time
import traceback
from typing import Any

import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from uav_sim.config.options import Executor as ExecutorKind
from uav_sim.config.options import Mode, Role
from uav_sim.ros.launch.protocol import (
    POLL_S,
    PROFILE_ENV,
    STOP_STACKS_AFTER_S,
    TEARDOWN_S,
    Command,
    Event,
    WorkerArgs,
    event_line,
    parse_command,
)

EXECUTORS = tuple(e.value for e in ExecutorKind)
STATE_WAIT_S = 2.0  # a takeover: after this long without its UAV's state of the step asked, the newest heard


def emit(event: Event, **fields: Any) -> None:
    """One event line on stdout; an error's trace goes to stderr (the log keeps the whole story)."""
    sys.stdout.write(event_line(event, **fields) + "\n")
    sys.stdout.flush()
    if event is Event.ERROR:
        sys.stderr.write(fields.get("trace", "") + "\n")
        sys.stderr.flush()


def make_node(name: str) -> Node:
    from uav_msgs_py.topics import CLOCK_NODE, LEADER_NODE, RECORDER_NODE, VIEW_NODE

    if name.startswith("uav_"):
        from uav_sim.ros.nodes.uav_node import UavNode
        return UavNode(name)
    if name == LEADER_NODE:
        from uav_sim.ros.nodes.leader_node import LeaderNode
        return LeaderNode(name)
    if name == CLOCK_NODE:
        from uav_sim.ros.nodes.clock_node import ClockNode
        return ClockNode(name)
    if name == RECORDER_NODE:
        from uav_sim.ros.nodes.recorder import RecorderNode
        return RecorderNode(name)
    if name == VIEW_NODE:
        from uav_sim.ros.nodes.formation_view_node import FormationViewNode
        return FormationViewNode(name)
    raise ValueError(f"unknown node name {name!r}")


def make_executor(kind: str) -> Executor:
    if kind == ExecutorKind.EVENTS:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


class Control:
    """Commands from stdin (and signals), read on a thread; the worker's 20 ms poll timer
    acts on them, so no guard condition is needed (the EventsExecutor supports none)."""

    def __init__(self):
        self.start_at: float | None = None
        self.stop = False
        self.lost: set[str] = set()  # nodes the orchestrator saw die (a recorder stops waiting for them)
        self.rejoined: set[str] = set()  # restarted nodes that are up (the clock may go on)
        self.takeover: tuple[int, float] | None = None  # a standby: (the state's step, when asked)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in sys.stdin:
            parsed = parse_command(line)
            if parsed is not None:
                self.apply(*parsed)
        self.stop = True  # orchestrator gone: stop rather than run headless

    def apply(self, command: Command, args: list[str]) -> None:
        if command is Command.START:
            self.start_at = float(args[0]) if args else time.time()
        elif command is Command.STOP:
            self.stop = True
            # a stop that hangs leaves every thread's stack in this worker's log, before
            # the orchestrator kills it (protocol.STOP_TIMEOUT_S)
            faulthandler.dump_traceback_later(STOP_STACKS_AFTER_S, exit=False)
        elif command is Command.LOST:
            self.lost |= set(args)
        elif command is Command.REJOINED:
            self.rejoined |= set(args)
        elif command is Command.TAKEOVER and len(args) == 1:
            self.takeover = (int(args[0]), time.monotonic())

    def on_signal(self, *_: Any) -> None:
        self.stop = True


def _pause_self(seconds: float) -> None:
    """The injected pause: say so (the orchestrator sends SIGCONT after `seconds`), then stop."""
    emit(Event.PAUSING, seconds=seconds)
    os.kill(os.getpid(), signal.SIGSTOP)


def cpu_now() -> float:
    t = os.times()
    return t.user + t.system


def max_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


class WorkerLoop:
    """The worker's progress, driven by its 20 ms poll timer: readiness, the start, completion,
    the recorders' requests, and the end (`finished`, which the executor spins until)."""

    def __init__(self, nodes: list[Node], control: Control, intra_process: Any):
        self.nodes, self.control, self.intra = nodes, control, intra_process
        self.mission = [n for n in nodes if n.role in (Role.UAV, Role.LEADER)]
        self.clocks = [n for n in nodes if n.role == Role.CLOCK]
        self.recorders = [n for n in nodes if n.role == Role.RECORDER]
        for view in (n for n in nodes if n.role == Role.VIEW):
            view.attach_to(self.recorders[0])  # node_groups / select_part keep the two together
        self.ready = self.started = self.done = self.recorded = False
        self.refresh_at = self.progress_at = 0.0
        self.cpu_start: float | None = None
        self.cpu_done: float | None = None
        self.finished = Future()
        self._timer: Any = None

    def poll(self) -> None:
        """Every 20 ms of wall time: readiness, start, completion, stop (kept off the hot path)."""
        if self.control.stop:
            self.finished.set_result(True)
            return
        bus = self.intra.bus()
        if bus is not None and time.monotonic() >= self.refresh_at:
            self.refresh_at = time.monotonic() + self.intra.REFRESH_S
            bus.refresh()  # a reader of another process matched since (topic echo) gets DDS from now on
        if not self.ready and all(n.matched() for n in self.nodes):
            self.ready = True
            emit(Event.READY, nodes=[n.get_name() for n in self.nodes])
        if self.ready and not self.started and self.control.start_at is not None:
            self.start()
        stepping = self.mission + self.clocks
        if self.started and not self.done and stepping and all(n.done for n in stepping):
            self.done = True
            self.cpu_done = cpu_now()
            emit(Event.DONE, nodes=[n.get_name() for n in stepping])
        self._take_over()
        for c in self.clocks:
            for name in self.control.rejoined - c.ready_rejoiners:
                c.rejoin_ready(name)
        self._check_recorded()

    def start(self) -> None:
        """START: the realtime nodes' timers at t0 + k dt, the clocks' first step."""
        from uav_sim.ros.nodes.mission_node import tick_process

        self.started = True
        self.cpu_start = cpu_now()
        # collect the set-up's garbage now and keep it out of later collections, instead of a
        # full collection (13-42 ms measured with 24 UAV nodes) in the mission's first steps
        gc.collect()
        gc.freeze()
        start_at = self.control.start_at
        delay = start_at - time.time()
        realtime = [n for n in self.mission if n.mode == Mode.REALTIME]
        if delay < 0 and realtime:  # late: start on the next step boundary, so ticks keep t0's phase
            delay %= realtime[0].scenario.dt
        if delay > 0:
            time.sleep(delay)  # realtime: every process starts its timers at t0 + k dt
        if realtime:  # one timer ticks every node: one executor wake-up a period, not one a node; made
            # before step 0 is published, as its phase is its creation time

            def tick_all() -> None:
                tick_process(realtime, realtime[0].due_step())  # the due step, read once for the whole tick
                if all(n.done for n in realtime):
                    self._timer.cancel()

            self._timer = realtime[0].create_timer(realtime[0].scenario.dt, tick_all)
        with self.intra.held():  # step 0 handed over once every node has started (no drain timer armed)
            for n in realtime:
                n.start_realtime(start_at)
        for c in self.clocks:
            c.start()

    def _take_over(self) -> None:
        """A standby whose UAV was killed: resume from the UAV's state of the step asked (the one before
        the kill), as soon as it has heard it; after STATE_WAIT_S, from the newest it heard."""
        for r in self.recorders:
            r.drop(self.control.lost)
        for c in self.clocks:
            c.lost(self.control.lost)
        if self.control.takeover is None:
            return
        step, asked = self.control.takeover
        for n in (n for n in self.mission if n.rules.standby):
            newest = n.shadow.newest()
            if (newest is None or newest[0] < step) and time.monotonic() - asked <= STATE_WAIT_S:
                return
            if newest is None:
                raise RuntimeError(f"{n.get_name()}: a standby that heard no state of its UAV cannot take over")
            n.take_over(newest[1], newest[0])
            emit(Event.TOOK_OVER, node=n.get_name(), step=newest[0])
        self.control.takeover = None

    def _check_recorded(self) -> None:
        if not self.recorders or self.recorded:
            return
        if all(r.complete() for r in self.recorders):
            self.recorded = True
            self.cpu_done = cpu_now()
            emit(Event.RECORDED, counts=self.recorders[0].counts)
        elif self.started and time.monotonic() - self.progress_at >= 1.0:
            self.progress_at = time.monotonic()  # what the orchestrator reports if it stalls
            emit(Event.RECORDING, counts=dict(self.recorders[0].counts))

    def close_and_report(self) -> int:
        """Close the recorders' bags, then one report per node; 1 if a bag could not be finished."""
        code = 0
        for r in self.recorders:
            try:
                r.close()
            except Exception as exc:  # the bag could not be finished: say so, and still report
                emit(Event.ERROR, message=f"bag not finished: {exc}")
                code = 1
        done = self.cpu_start is not None and self.cpu_done is not None
        mission_cpu = self.cpu_done - self.cpu_start if done else None
        for n in self.nodes:
            if getattr(getattr(n, "rules", None), "standby", False):
                continue  # a standby never needed: it was no part of the mission
            bus = self.intra.bus()
            emit(Event.REPORT, **n.report(), process_cpu_s=cpu_now(), mission_cpu_s=mission_cpu,
                 process_intra=bus.stats() if bus is not None else None,
                 process_nodes=len(self.nodes), process_pid=os.getpid(), process_max_rss_mb=max_rss_mb(),
                 process_sched_fifo=os.sched_getscheduler(0) == os.SCHED_FIFO)
        emit(Event.REPORTED)  # every report is out and the bag is closed: the tear-down cannot lose anything
        return code


def start_nodes(args: WorkerArgs) -> list[Node]:
    """The worker's nodes, each mission node with its injected fault or respawn state."""
    from uav_sim.ros.nodes.mission_node import MissionNode

    nodes = [make_node(n) for n in args.nodes]
    for node in nodes:
        if isinstance(node, MissionNode):
            node.kill_at_step = args.kill_at
            if args.pause_at is not None:
                node.pause_at = (args.pause_at, args.pause_s, _pause_self)
            if args.standby:
                node.stand_by()
    return nodes


def main(argv: list[str] | None = None) -> int:
    args, ros_args = WorkerArgs.parse(sys.argv[1:] if argv is None else argv)
    if args.rt_priority:  # before rclpy.init: the DDS threads it starts inherit the policy
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
    rclpy.init(args=["worker", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    from uav_sim.ros.transport import intra_process

    if args.intra_process:
        intra_process.enable()
    try:
        nodes = start_nodes(args)
    except Exception as exc:  # a node that cannot start says why, in one line
        emit(Event.ERROR, message=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc(limit=3))
        rclpy.try_shutdown()
        return 1
    executor = make_executor(args.executor)
    for node in nodes:
        executor.add_node(node)
    control = Control()
    signal.signal(signal.SIGTERM, control.on_signal)
    signal.signal(signal.SIGINT, control.on_signal)
    loop = WorkerLoop(nodes, control, intra_process)
    nodes[0].create_timer(POLL_S, loop.poll)
    code = 0
    try:
        while not loop.finished.done():  # finite timeouts: the EventsExecutor hangs on infinite ones
            executor.spin_until_future_complete(loop.finished, timeout_sec=0.5)  # its loop runs in C++
    except Exception as exc:
        emit(Event.ERROR, message=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc(limit=5))
        code = 1
    finally:
        code = max(code, loop.close_and_report())
        # a tear-down in rclpy or Fast DDS that hangs (seen once in CI, 15 s) ends the process
        watchdog = threading.Timer(TEARDOWN_S, os._exit, args=(code,))
        watchdog.daemon = True
        watchdog.start()
        executor.shutdown(timeout_sec=1.0)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    return code


def profiled_main() -> int:
    """main(), under cProfile when UAV_FORMATION_PROFILE names a directory (for benchmarks)."""
    out = os.environ.get(PROFILE_ENV)
    if not out:
        return main()
    import cProfile

    prof = cProfile.Profile()
    try:
        return prof.runcall(main)
    finally:
        names = next((a for a in sys.argv if "," in a or a.startswith(("uav_", "virtual", "clock", "recorder"))), "w")
        prof.dump_stats(os.path.join(out, f"{names.split(',')[0]}.prof"))


if __name__ == "__main__":
    sys.exit(profiled_main())
