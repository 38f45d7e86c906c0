"""What a respawn's warm standby keeps of its inputs until it takes over (pure: no ROS).

A standby hears every input of its UAV from the start, but decoding, checking and filing each
message would cost it what a flying node's inputs cost, on a machine where every process
competes for the same cores. So it keeps the serialized messages only, as few as a rejoin can
read, and hands them to the step rules at the takeover:

- realtime: the newest two of each topic (a step reads the latest message, or the one it
  replaced when the latest is already of its own step: core.inbox.realtime_inputs);
- lockstep: the messages of the step before the rejoin step and later (a rejoin at step r reads
  the inputs of r - 1; the clock holds the mission there until the standby has taken over).

Each topic's messages stay in arrival order, so the hand-over replays what the standby heard.
"""

from __future__ import annotations

from collections import deque

__all__ = ["HeldInputs"]

REALTIME_KEPT = 2  # a realtime step reads the latest message of an input, or the one it replaced


class HeldInputs:
    """Serialized input messages a standby keeps: per topic, in arrival order."""

    def __init__(self, lockstep: bool, rejoin_step: int):
        self.lockstep, self.first_step = lockstep, rejoin_step - 1
        self.kept: dict[str, deque] = {}
        self.seen = 0  # messages heard while standing by (kept or not)

    def keep(self, topic: str, step: int, data: bytes) -> None:
        """A message of `step` heard on `topic`."""
        self.seen += 1
        box = self.kept.get(topic)
        if box is None:
            box = self.kept[topic] = deque(maxlen=None if self.lockstep else REALTIME_KEPT)
        if not self.lockstep or step >= self.first_step:
            box.append(data)

    def drain(self) -> list[tuple[str, bytes]]:
        """Every kept message, topic by topic in arrival order; the store is empty after."""
        out = [(topic, data) for topic, box in self.kept.items() for data in box]
        self.kept.clear()
        return out
