"""Worker process: one or more mission nodes in one executor, driven over stdin/stdout.

    python -m uav_sim.ros.launch.worker --nodes uav_1,uav_2 [--executor single|events] \
        --ros-args --params-file RUN_DIR/params.yaml

Every node reads its parameters (scenario file, mode, identity) from the ROS parameter
file. The worker speaks JSON lines: it prints {"event": "ready"} once every publisher of
its nodes has matched all planned subscribers (no fixed sleeps), {"event": "done"} when
its mission nodes published the last step, {"event": "recorded"} when a recorder holds
every message, and one {"event": "report", ...} per node at the end. It reads
"START <t0_wall>" (realtime: first step at that time.time()) and "STOP" on stdin; SIGINT
and SIGTERM act like STOP, so a recorder always closes its bag.
"""

from __future__ import annotations

import argparse
import faulthandler
import gc
import json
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

EXECUTORS = ("single", "events")


def emit(event: str, **fields: Any) -> None:
    sys.stdout.write(json.dumps({"event": event, **fields}) + "\n")
    sys.stdout.flush()
    if event == "error":  # the log keeps the whole story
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
    if kind == "events":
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
        self.state_requests: dict[str, int] = {}  # topic -> step: a recorder's newest state, for a respawn
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in sys.stdin:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "START":
                self.start_at = float(parts[1]) if len(parts) > 1 else time.time()
            elif parts[0] == "STOP":
                self.stop = True
                # a stop that hangs leaves every thread's stack in this worker's log, before
                # the orchestrator kills it (it waits STOP_TIMEOUT_S = 15 s)
                faulthandler.dump_traceback_later(STOP_STACKS_AFTER_S, exit=False)
            elif parts[0] == "LOST":
                self.lost |= set(parts[1:])
            elif parts[0] == "REJOINED":
                self.rejoined |= set(parts[1:])
            elif parts[0] == "LAST" and len(parts) == 3:
                self.state_requests[parts[1]] = int(parts[2])
        self.stop = True  # orchestrator gone: stop rather than run headless

    def on_signal(self, *_: Any) -> None:
        self.stop = True


def _pause_self(seconds: float) -> None:
    """The injected pause: say so (the orchestrator sends SIGCONT after `seconds`), then stop."""
    emit("pausing", seconds=seconds)
    os.kill(os.getpid(), signal.SIGSTOP)


STOP_STACKS_AFTER_S = 10.0  # a stop not over by then writes the stacks to stderr (the log)
TEARDOWN_S = 5.0  # after its reports, a worker's tear-down gets this long before the process ends anyway


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    own = argv[: len(argv) - len(ros_args)]
    ap = argparse.ArgumentParser(prog="uav_sim.ros.launch.worker")
    ap.add_argument("--nodes", required=True, help="comma-separated node names")
    ap.add_argument("--executor", choices=EXECUTORS, default="single")
    ap.add_argument("--kill-at", type=int, help="fault: SIGKILL this process before computing this step")
    ap.add_argument("--pause-at", type=int, help="fault: SIGSTOP this process before this step ...")
    ap.add_argument("--pause-s", type=float, default=1.0, help="... for this long (the orchestrator resumes it)")
    ap.add_argument("--rejoin-state", help="respawn: JSON file with the vehicle's last recorded state")
    ap.add_argument("--rt-priority", type=int, help="run under SCHED_FIFO at this priority (the CLI checked it)")
    ap.add_argument("--intra-process", choices=("on", "off"), default="on",
                    help="hand messages between this process's nodes over directly (transport.intra_process)")
    args = ap.parse_args(own)
    if args.rt_priority:  # before rclpy.init: the DDS threads it starts inherit the policy
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))

    rclpy.init(args=["worker", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    from uav_sim.ros.nodes.mission_node import MissionNode, tick_process
    from uav_sim.ros.transport import intra_process

    if args.intra_process == "on":
        intra_process.enable()

    nodes = []
    try:
        nodes = [make_node(n) for n in args.nodes.split(",") if n]
    except Exception as exc:  # a node that cannot start says why, in one line
        emit("error", message=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc(limit=3))
        rclpy.try_shutdown()
        return 1
    executor = make_executor(args.executor)
    for node in nodes:
        executor.add_node(node)
        if isinstance(node, MissionNode):
            node.kill_at_step = args.kill_at
            if args.pause_at is not None:
                node.pause_at = (args.pause_at, args.pause_s, _pause_self)
            if args.rejoin_state:
                import numpy as np

                with open(args.rejoin_state) as f:
                    node.rejoin_state = np.array(json.load(f)["state"], dtype=float)
    control = Control()
    signal.signal(signal.SIGTERM, control.on_signal)
    signal.signal(signal.SIGINT, control.on_signal)

    mission = [n for n in nodes if n.role in ("uav", "leader")]
    clocks = [n for n in nodes if n.role == "clock"]
    recorders = [n for n in nodes if n.role == "recorder"]
    for view in (n for n in nodes if n.role == "view"):
        view.attach_to(recorders[0])  # node_groups / select_part keep the two together
    state: dict[str, Any] = {"ready": False, "started": False, "done": False, "recorded": False}
    cpu_marks: dict[str, float] = {}

    def max_rss_mb() -> float:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB

    def cpu_now() -> float:
        t = os.times()
        return t.user + t.system
    finished = Future()

    def tick_all(realtime: list, timer: Any) -> None:
        tick_process(realtime, realtime[0].due_step())  # the due step, read once for the whole tick
        if all(n.done for n in realtime):
            timer.cancel()

    def poll() -> None:
        """Every 20 ms of wall time: readiness, start, completion, stop (kept off the hot path)."""
        if control.stop:
            finished.set_result(True)
            return
        bus = intra_process.bus()
        if bus is not None and time.monotonic() >= state.get("refresh_at", 0.0):
            state["refresh_at"] = time.monotonic() + intra_process.REFRESH_S
            bus.refresh()  # a reader of another process matched since (topic echo) gets DDS from now on
        if not state["ready"] and all(n.matched() for n in nodes):
            state["ready"] = True
            emit("ready", nodes=[n.get_name() for n in nodes])
        if state["ready"] and not state["started"] and control.start_at is not None:
            state["started"] = True
            cpu_marks["start"] = cpu_now()
            # collect the set-up's garbage now and keep it out of later collections, instead of a
            # full collection (13-42 ms measured with 24 UAV nodes) in the mission's first steps
            gc.collect()
            gc.freeze()
            delay = control.start_at - time.time()
            realtime = [n for n in mission if n.mode == "realtime"]
            if delay < 0 and realtime:  # late: start on the next step boundary, so ticks keep t0's phase
                delay %= realtime[0].scenario.dt
            if delay > 0:
                time.sleep(delay)  # realtime: every process starts its timers at t0 + k dt
            if realtime:  # one timer ticks every node: one executor wake-up a period, not one a node; made
                # before step 0 is published, as its phase is its creation time
                shared = realtime[0].create_timer(realtime[0].scenario.dt, lambda: tick_all(realtime, shared))
            with intra_process.held():  # step 0 handed over once every node has started (no drain timer armed)
                for n in realtime:
                    n.start_realtime(control.start_at)
            for c in clocks:
                c.start()
        if state["started"] and not state["done"] and mission + clocks and all(n.done for n in mission + clocks):
            state["done"] = True
            cpu_marks["done"] = cpu_now()
            emit("done", nodes=[n.get_name() for n in mission + clocks])
        for r in recorders:
            r.drop(control.lost)
            for topic, step in list(control.state_requests.items()):
                newest = r.newest_state(topic)
                asked = state.setdefault("asked", {}).setdefault(topic, time.monotonic())
                # the state of the step before the kill; after 2 s, the newest there is
                if (newest is not None and newest[0] >= step) or time.monotonic() - asked > 2.0:
                    del control.state_requests[topic]
                    emit("last_state", topic=topic, step=newest[0] if newest else None,
                         state=newest[1] if newest else None)
        for c in clocks:
            for name in control.rejoined - c.ready_rejoiners:
                c.rejoin_ready(name)
        if recorders and not state["recorded"]:
            if all(r.complete() for r in recorders):
                state["recorded"] = True
                cpu_marks["done"] = cpu_now()
                emit("recorded", counts=recorders[0].counts)
            elif state["started"] and time.monotonic() - state.get("progress_at", 0.0) >= 1.0:
                state["progress_at"] = time.monotonic()  # what the orchestrator reports if it stalls
                emit("recording", counts=dict(recorders[0].counts))

    nodes[0].create_timer(0.02, poll)
    code = 0
    try:
        while not finished.done():  # finite timeouts: the EventsExecutor hangs on infinite ones
            executor.spin_until_future_complete(finished, timeout_sec=0.5)  # its loop runs in C++
    except Exception as exc:
        emit("error", message=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc(limit=5))
        code = 1
    finally:
        for r in recorders:
            try:
                r.close()
            except Exception as exc:  # the bag could not be finished: say so, and still report
                emit("error", message=f"bag not finished: {exc}")
                code = 1
        mission_cpu = cpu_marks["done"] - cpu_marks["start"] if {"start", "done"} <= cpu_marks.keys() else None
        for n in nodes:
            bus = intra_process.bus()
            emit("report", **n.report(), process_cpu_s=cpu_now(), mission_cpu_s=mission_cpu,
                 process_intra=bus.stats() if bus is not None else None,
                 process_nodes=len(nodes), process_max_rss_mb=max_rss_mb(),
                 process_sched_fifo=os.sched_getscheduler(0) == os.SCHED_FIFO)
        emit("reported")  # every report is out and the bag is closed: the tear-down cannot lose anything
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
    out = os.environ.get("UAV_FORMATION_PROFILE")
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
