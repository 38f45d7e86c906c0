"""A restarted node's rejoin, on evidence: the clock goes on only once every endpoint that talks
with the newcomer has matched it.

Why: a respawned node that the clock lets rejoin too early misses the messages of its rejoin
step (its neighbours' and the clock's publishers had not matched its new subscriptions yet, and
the data topics keep nothing for late joiners), and the run then differs from the others. The
publishers' matched counts say nothing here: the killed process's subscriptions stay matched
until their DDS lease runs out (about 20 s), so a count is already "full" before the newcomer is
seen. What does tell is the cumulative number of matches of each endpoint (the DDS matched
status's total_count), which only grows: every endpoint on a topic the newcomer subscribes to
(a publisher) or publishes (a subscription) must have made one more match per newcomer endpoint
since the worker was ready.

The protocol (protocol.Command.MATCH, Event.MATCHED): the orchestrator asks every live worker
once, each answers when its endpoints have matched the newcomer, and the orchestrator sends
REJOINED to the clock when all have answered (RejoinGate), or after MATCH_TIMEOUT_S with a
warning. Pure Python: both sides and the tests import it without ROS.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

from uav_sim.config.scenario import Scenario
from uav_sim.ros.launch.protocol import Command, Event

MATCH_TIMEOUT_S = 30.0  # the newcomer still unmatched by then: warn and let the clock go on


def rejoin_topics(s: Scenario, mode: str, node: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(topics the node subscribes to, topics it publishes), from the mission plan."""
    from uav_sim.core.plan import mission_plan

    plan = next(p for p in mission_plan(s, mode) if p.name == node)
    return plan.subscribes, plan.publishes


def match_args(node: str, ins: Iterable[str], outs: Iterable[str]) -> list[str]:
    """MATCH's arguments: the node, its input topics and its output topics (comma-separated; '-' for none)."""
    return [node, ",".join(ins) or "-", ",".join(outs) or "-"]


def parse_match_args(args: list[str]) -> tuple[str, tuple[str, ...], tuple[str, ...]] | None:
    """(node, input topics, output topics) of MATCH's arguments; None if malformed."""
    if len(args) != 3:
        return None

    def topics(text: str) -> tuple[str, ...]:
        return () if text == "-" else tuple(t for t in text.split(",") if t)

    return args[0], topics(args[1]), topics(args[2])


class MatchBook:
    """A worker's side: the matches each of its endpoints must have made for the newcomers asked about.

    An endpoint is (kind, topic, index), kind "pub" or "sub" (index: endpoints of one topic in
    the process, one a node); `ready` holds each one's total match count
    when the worker became ready; a newcomer adds one match to every publisher on a topic it
    subscribes to and to every subscription on a topic it publishes."""

    def __init__(self, ready: dict[tuple[str, str, int], int]):
        self.ready = dict(ready)
        self.wanted: Counter = Counter()
        self.asked: set[str] = set()
        self.pending: set[str] = set()

    def ask(self, node: str, ins: Iterable[str], outs: Iterable[str]) -> None:
        """The orchestrator asks whether this worker's endpoints have matched the restarted `node`."""
        if node in self.asked:
            return
        self.asked.add(node)
        self.pending.add(node)
        for kind, topics in (("pub", ins), ("sub", outs)):
            for topic in set(topics):
                for key in self.ready:
                    if key[:2] == (kind, topic):
                        self.wanted[key] += 1

    def missing(self, totals: dict[tuple[str, str, int], int]) -> list[str]:
        """Endpoints ("pub /uav_3/consensus") that have not made their matches yet."""
        return [f"{key[0]} {key[1]}" for key, n in sorted(self.wanted.items())
                if totals.get(key, 0) < self.ready[key] + n]

    def answer(self, totals: dict[tuple[str, str, int], int]) -> list[str]:
        """The newcomers to answer for now (all asked are matched): [] while any endpoint is missing."""
        if not self.pending or self.missing(totals):
            return []
        done, self.pending = sorted(self.pending), set()
        return done


class RejoinGate:
    """The orchestrator's side: REJOINED for a newcomer once every live worker asked has answered,
    or once MATCH_TIMEOUT_S have passed (then with the workers that did not)."""

    def __init__(self, node: str, workers: Iterable[str], now: float, timeout_s: float = MATCH_TIMEOUT_S):
        self.node, self.waiting, self.deadline = node, set(workers), now + timeout_s
        self.released = False

    def answer(self, worker: str) -> None:
        self.waiting.discard(worker)

    def gone(self, worker: str) -> None:
        """A worker that exited answers no more: stop waiting for it."""
        self.waiting.discard(worker)

    def release(self, now: float) -> tuple[bool, list[str]]:
        """(send REJOINED now, the workers still unmatched when the timeout made it go on); once only."""
        if self.released or (self.waiting and now < self.deadline):
            return False, []
        self.released = True
        return True, sorted(self.waiting)


class Rejoins:
    """The orchestrator's rejoins: ask the live workers about a newcomer, collect their answers,
    and send REJOINED to the clock's worker when its gate opens.

    Workers are duck-typed (name, ready, faulted, send): the launch's Worker, or a test's stand-in.
    `post(worker, event)` puts an event into the orchestrator's queue (the timeout comes that way,
    so every decision is taken on its thread); `log(entry)` keeps what happened (the fault log)."""

    def __init__(self, s: Scenario, mode: str, post: Callable[[Any, dict], None], log: Callable[[dict], None],
                 timeout_s: float = MATCH_TIMEOUT_S):
        self.s, self.mode, self.post, self.log, self.timeout_s = s, mode, post, log, timeout_s
        self.gates: dict[str, RejoinGate] = {}
        self.clocks: dict[str, Any] = {}
        self.endpoints: Counter = Counter()  # newcomer -> endpoints the workers checked for it

    def newcomer(self, w: Any, workers: Iterable[Any], clock: Any) -> None:
        """A respawned worker is ready: ask every other live, ready worker whether it has matched it."""
        node = w.respawn_of
        asked = [c for c in workers if c is not w and c.ready and not c.faulted]
        self.gates[node] = RejoinGate(node, [c.name for c in asked], time.monotonic(), self.timeout_s)
        self.clocks[node] = clock
        ins, outs = rejoin_topics(self.s, self.mode, node)
        for c in asked:
            c.send(Command.MATCH, *match_args(node, ins, outs))
        timer = threading.Timer(self.timeout_s, self.post, args=(w, {"event": Event.MATCHED.value, "node": node,
                                                                        "timeout": True}))
        timer.daemon = True
        timer.start()
        self._release(node)  # nobody to ask

    def matched(self, w: Any, event: dict) -> None:
        """A worker's MATCHED (or the timeout's): let the clock go on if that was the last one."""
        node = event.get("node")
        if node not in self.gates:
            return
        if not event.get("timeout"):
            self.gates[node].answer(w.name)
            self.endpoints[node] += int(event.get("endpoints") or 0)
        self._release(node, force=bool(event.get("timeout")))

    def _release(self, node: str, force: bool = False) -> None:
        gate = self.gates[node]
        now = time.monotonic()
        go, late = gate.release(gate.deadline if force else now)
        if not go:
            return
        waited = now - (gate.deadline - self.timeout_s)
        entry = {"fault": "rejoin", "nodes": [node], "wall": time.time(), "matched_after_s": round(waited, 3),
                 "endpoints_matched": self.endpoints[node]}
        if late:
            entry["unmatched"] = late
            logging.getLogger(__name__).warning("%s rejoins although %s did not match it within %.0f s",
                                                node, ", ".join(late), self.timeout_s)
        self.log(entry)
        self.clocks[node].send(Command.REJOINED, node)
