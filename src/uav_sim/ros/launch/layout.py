"""Where a mission's nodes run: packed into processes, on a domain, within this machine's means."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

from uav_msgs_py.topics import CLOCK_NODE, LEADER_NODE, RECORDER_NODE, VIEW_NODE, uav_name
from uav_sim.config.options import Layout, Mode
from uav_sim.config.scenario import ConfigError, Scenario

WORKER_MEMORY_MB = 100.0  # proportional set size of one worker process (measured: 92-104 MB)
ALL_IN_ONE = Layout.ALL  # every node of the mission in one process

# CPU time of a mission step, ms: a N + b N^2 for N UAV nodes, from benchmarks/results/scale.md
# (lockstep, EventsExecutor, "CPU ms per step (all processes)"). a by layout: every node in one
# process, the "all" rows of N = 24 and 48 (2.37 and 6.39 ms) fit with b; K = 8 nodes per process,
# 0.91-1.01 ms per node (N = 24, 48); one process per node, 1.6-2.2 ms per node (N = 12, 24): the
# largest. b: that fit's growth, taken for every layout.
NODE_STEP_CPU_MS = {"all": 0.064, "packed": 1.0, "single": 2.2}
NODE_STEP_CPU_GROWTH_MS = 0.00143
LOCKSTEP_SLOWDOWN = 5.0  # lockstep: refused beyond this many times the mission time ...
LOCKSTEP_MIN_WALL_S = 60.0  # ... when that is also longer than this (a short mission is only waited for)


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


def cpu_ms_per_step(n: int, nodes_per_process: int | str) -> float:
    """Estimated CPU time, all processes together, of one step of N UAV nodes (ms)."""
    layout = "all" if nodes_per_process == ALL_IN_ONE or int(nodes_per_process) >= n else \
        "single" if int(nodes_per_process) == 1 else "packed"
    return NODE_STEP_CPU_MS[layout] * n + NODE_STEP_CPU_GROWTH_MS * n * n


def check_cpu(n: int, nodes_per_process: int | str, processes: int, *, mode: str, dt: float, duration: float,
              cores: int | None = None, force: bool = False) -> None:
    """Refuse, before anything starts, a mission this machine's CPU cannot fly (ConfigError), unless force.

    A worker process runs its nodes in one Python thread, so the mission has min(cores,
    processes) cores. Realtime: refused when a step needs more CPU than a period of dt gives
    those cores (every node would fall behind). Lockstep: refused when the estimated wall time
    exceeds LOCKSTEP_SLOWDOWN times the mission time and LOCKSTEP_MIN_WALL_S.
    """
    if force or n == 0:
        return
    cores = cores or len(os.sched_getaffinity(0))
    usable = max(1, min(cores, processes))
    wall_ms = cpu_ms_per_step(n, nodes_per_process) / usable  # per step
    est = f"about {wall_ms * usable:.3g} ms of CPU per step for {n} UAV nodes on {usable} core(s)"
    if mode == Mode.REALTIME and wall_ms > dt * 1000:
        raise ConfigError("scenario", "", f"{est}, more than the {dt * 1000:g} ms period: realtime would fall "
                          "behind; pack nodes (--nodes-per-process all), fly lockstep, or give --force")
    wall_s = wall_ms / 1000 * duration / dt
    if mode == Mode.LOCKSTEP and wall_s > max(LOCKSTEP_SLOWDOWN * duration, LOCKSTEP_MIN_WALL_S):
        raise ConfigError("scenario", "", f"{est}: about {wall_s:.0f} s of stepping for {duration:g} s of "
                          f"mission (more than {LOCKSTEP_SLOWDOWN:g}x); pack nodes (--nodes-per-process all), "
                          "use fewer UAVs, or give --force")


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
    if mode == Mode.LOCKSTEP:
        groups.append([CLOCK_NODE])
    groups.append([RECORDER_NODE, VIEW_NODE])
    if nodes_per_process == ALL_IN_ONE:
        groups = [[n for g in groups for n in g]]
    return [g for g in ([n for n in grp if part is None or n in part] for grp in groups) if g]


@contextlib.contextmanager
def reserved_domain(domain: int | None, error: type[Exception] = RuntimeError) -> Iterator[int]:
    """The given ROS_DOMAIN_ID, or a free one held for the duration (domain_coordinator).
    error: what an OSError inside becomes (domain_id's generator would take it for a busy
    port and yield again)."""
    if domain is not None:
        yield domain
        return
    from domain_coordinator import domain_id

    with domain_id() as d:
        try:
            yield d
        except OSError as exc:
            raise error(f"{type(exc).__name__}: {exc}") from exc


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
