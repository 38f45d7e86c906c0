"""What a mission node holds of its inputs between steps, and the stale rule (pure: no ROS).

lockstep: one inbox per input topic, keyed by step, as messages may arrive in any order;
step k takes every input's message of step k-1. The inputs of a neighbour the clock
dropped are parked aside (still filled, never waited for) until it rejoins.

realtime: the latest message of each input and the one it replaced (a node earlier in the
tick may already have published step k: realtime_inputs then takes the one before). A
neighbour whose newest message is STALE_STEPS old is stale: its node leaves it out until
it publishes again (core.step_rules).
"""

from __future__ import annotations

from collections.abc import Container
from typing import Any

STALE_STEPS = 50  # realtime: a neighbour silent this many steps (0.5 s at 100 Hz) is left out until it returns
# realtime: a node this many steps behind the wall clock and its inputs rejoins instead of replaying
# (StepRules, docs/faults.md). STALE_STEPS: by then its neighbours have left it out as silent (inbox), so they take
# it back as they take any returning node, faded in; a shorter lag is replayed, and they fold its late
# messages in as they come. 12 times the worst node's period p99 in benchmarks/results/realtime_check.md
# (40 ms): jitter never does it; and a gap this long is what the recorder takes as a skip (records.gaps)
PAUSE_REJOIN_STEPS = STALE_STEPS


def realtime_inputs(k: int, latest: dict[str, tuple], before: dict[str, tuple]) -> dict[str, tuple]:
    """realtime: {topic: (step, payload)} for step k: the latest message of each input; but
    where the latest is already of step k or later (its publisher stepped first: a node
    earlier in its process's tick, another process ahead in phase), the one it replaced, if
    that is of step k-1 or earlier: the step-(k-1) value of DESIGN.md section 3, not the newer
    one moved back along its rates (LocalWorld.fill)."""
    inputs = dict(latest)
    for topic, (step, _) in latest.items():
        if step >= k:
            prev = before.get(topic)
            if prev is not None and prev[0] < k:
                inputs[topic] = prev
    return inputs


class Inbox:
    """The inputs of one node, per topic; `owner` maps each topic to the node that publishes it."""

    def __init__(self) -> None:
        self.owner: dict[str, str] = {}  # input topic -> its publisher's node name
        self.boxes: dict[str, dict[int, Any]] = {}  # lockstep: topic -> step -> payload
        self.parked: dict[str, dict[int, Any]] = {}  # lockstep: the boxes of dropped neighbours
        self.latest: dict[str, tuple[int, Any]] = {}  # realtime: topic -> (step, payload), the newest
        self.before: dict[str, tuple[int, Any]] = {}  # realtime: the message the latest one replaced
        self.stale_check_at = 0  # realtime: no input can be STALE_STEPS old before this step

    def add(self, topic: str, owner: str) -> None:
        """An input topic, published by node `owner`."""
        self.owner[topic] = owner
        self.boxes[topic] = {}

    # --- lockstep -------------------------------------------------------------------------
    def put(self, topic: str, step: int, payload: Any) -> None:
        """lockstep: keep a message of `step` (in its parked box if its owner was dropped)."""
        box = self.boxes.get(topic)
        (box if box is not None else self.parked[topic])[step] = payload

    def inputs_of(self, k: int) -> dict[str, tuple] | None:
        """lockstep: {topic: (k, payload)} of step k (every input not parked), or None while one is missing."""
        out = {}
        for topic, box in self.boxes.items():
            if k not in box:
                return None
            out[topic] = (k, box[k])
        return out

    def drop_before(self, k: int) -> None:
        """lockstep: forget the messages of the steps before k (they have been used)."""
        for box in self.boxes.values():
            for old in [s for s in box if s < k]:
                del box[old]

    def park(self, owners: Container[str]) -> None:
        """The inputs of these (dropped) nodes: set aside, no longer waited for."""
        for topic, owner in self.owner.items():
            if owner in owners:
                self.parked[topic] = self.boxes.pop(topic, None) or {}
                self.latest.pop(topic, None)
                self.before.pop(topic, None)

    def unpark(self, owners: Container[str], k: int) -> None:
        """The inputs of these (rejoined) nodes: inputs again from step k, with what they kept of step k-1 on."""
        for topic, owner in self.owner.items():
            if owner in owners:
                box = self.parked.pop(topic, {})
                self.boxes[topic] = {s: v for s, v in box.items() if s >= k - 1}

    # --- realtime -------------------------------------------------------------------------
    def put_latest(self, topic: str, step: int, payload: Any) -> None:
        """realtime: a message becomes the topic's latest; the one it replaces is kept if older.
        An older message than the latest means an input's newest step fell: look again for stale ones."""
        old = self.latest.get(topic)
        if old is not None:
            if old[0] < step:
                self.before[topic] = old
            elif step < old[0]:
                self.stale_check_at = 0
        self.latest[topic] = (step, payload)

    def heard_all(self) -> bool:
        """realtime: every input has sent at least one message."""
        return all(t in self.latest for t in self.boxes)

    def realtime_inputs(self, k: int) -> dict[str, tuple]:
        """realtime: {topic: (step, payload)} that step k computes with (realtime_inputs)."""
        return realtime_inputs(k, self.latest, self.before)

    def stale(self, k: int, dropped: Container[str]) -> set[str]:
        """realtime: the owners, not dropped yet, whose newest message is more than STALE_STEPS before step k.

        None can go stale before the step after the oldest newest message is STALE_STEPS old,
        so this returns nothing, at once, before then (stale_check_at). An input's newest step
        only falls when an older message arrives after a newer one (put_latest) or when a
        dropped neighbour returns (look_again); both look again from the next step."""
        if k < self.stale_check_at:
            return set()
        stale = set()
        oldest = k
        for topic, owner in self.owner.items():
            latest = self.latest.get(topic)
            newest = latest[0] if latest else 0
            if owner not in dropped:
                if k - newest > STALE_STEPS:
                    stale.add(owner)
                else:
                    oldest = min(oldest, newest)
        self.stale_check_at = oldest + STALE_STEPS + 1
        return stale

    def look_again(self) -> None:
        """realtime: the next stale check looks at every input (a dropped neighbour is back)."""
        self.stale_check_at = 0
