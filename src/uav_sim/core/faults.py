"""Fault specs of `uav-formation run --fault`: kill:NODE@T and pause:NODE@T+D (pure), and how a
node injects them on itself (Faults) and emulates `--delay` (DelayLine).

T is mission time in seconds (the fault happens before the node computes step ceil(T/dt));
D is the wall-clock length of a pause. A killed node gets SIGKILL (no clean-up, like a
crash); a paused one SIGSTOP, then SIGCONT from the orchestrator after D seconds.
"""

from __future__ import annotations

import math
import os
import re
import signal
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from uav_sim.config.scenario import ConfigError

FAULT_KINDS = ("kill", "pause")
_SPEC = re.compile(r"(?P<kind>[a-z]+):(?P<node>[A-Za-z0-9_]+)@(?P<t>[0-9.eE+-]+?)(\+(?P<d>[0-9.eE+-]+))?")


@dataclass(frozen=True)
class Fault:
    kind: str
    node: str
    step: int
    pause_s: float = 0.0


def parse_fault(spec: str, node_names: list[str], dt: float, steps: int) -> Fault:
    """One --fault value -> Fault; ConfigError (one line, exit 2) for anything malformed."""
    m = _SPEC.fullmatch(spec.strip())
    if not m:
        raise ConfigError("--fault", "", f"{spec!r}: expected kill:NODE@T or pause:NODE@T+D (T, D in seconds)")
    kind, node = m["kind"], m["node"]
    if kind not in FAULT_KINDS:
        raise ConfigError("--fault", "", f"{spec!r}: unknown fault {kind!r} (expected one of {', '.join(FAULT_KINDS)})")
    if node not in node_names:
        raise ConfigError("--fault", "", f"{spec!r}: no node {node!r} in this mission (nodes: {', '.join(node_names)})")
    try:
        t = float(m["t"])
        d = float(m["d"]) if m["d"] is not None else None
    except ValueError:
        raise ConfigError("--fault", "", f"{spec!r}: T and D must be numbers") from None
    if not (math.isfinite(t) and 0.0 <= t <= steps * dt):
        raise ConfigError("--fault", "", f"{spec!r}: T must be within the mission (0..{steps * dt:g} s)")
    if kind == "pause":
        if d is None or not (math.isfinite(d) and d > 0):
            raise ConfigError("--fault", "", f"{spec!r}: a pause needs its length, pause:NODE@T+D with D > 0")
    elif d is not None:
        raise ConfigError("--fault", "", f"{spec!r}: a kill has no length (drop '+{m['d']}')")
    return Fault(kind, node, int(math.ceil(t / dt - 1e-9)), d or 0.0)


def _kill_self() -> None:
    os.kill(os.getpid(), signal.SIGKILL)  # the injected fault: no clean-up, like a crash


class Faults:
    """Fault injection of a node (`run --fault`; the worker sets them): SIGKILL before computing
    step kill_at_step; pause_at = (step, seconds, pause) calls pause(seconds) once, before that step."""

    def __init__(self, kill: Callable[[], None] = _kill_self) -> None:
        self.kill_at_step: int | None = None
        self.pause_at: tuple[int, float, Callable[[float], None]] | None = None
        self.kill = kill

    def check(self, k: int) -> None:
        """Before step k is computed."""
        if self.kill_at_step is not None and k >= self.kill_at_step:
            self.kill()
        if self.pause_at is not None and k >= self.pause_at[0]:
            _, seconds, pause = self.pause_at
            self.pause_at = None
            pause(seconds)


class DelayLine:
    """`--delay`: no kernel delay queue on this machine, so a node holds each message back
    `delay_s` and then hands it to `deliver` as if it had just arrived."""

    def __init__(self, delay_s: float, deliver: Callable[[str, Any], None],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.delay_s, self.deliver, self.clock = delay_s, deliver, clock
        self.queue: deque[tuple[float, str, Any]] = deque()

    def hold(self, topic: str, msg: Any) -> None:
        self.queue.append((self.clock() + self.delay_s, topic, msg))

    def release(self) -> None:
        """Deliver every message held for its delay by now, in arrival order."""
        now = self.clock()
        while self.queue and self.queue[0][0] <= now:
            _, topic, msg = self.queue.popleft()
            self.deliver(topic, msg)
