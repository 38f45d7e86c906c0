"""Intra-process delivery: serialized messages between the nodes of one process, without DDS.

What rclcpp's intra-process communication does, for rclpy's raw (bytes) endpoints, which
rclpy lacks. Every endpoint is still a real DDS publisher or subscription, so the ROS graph
(node info, matching, the readiness check, the inspection commands) is unchanged and
readers in other processes, `topic echo` included, get every message over DDS. What
changes is the hand-over inside the process:

- while every subscription matched to a topic's publisher is in the same process, a
  publish hands the bytes to them directly, in publish order, and writes nothing to DDS
  (Fast DDS's in-process delivery to every reader, and the executor's take and dispatch of
  each, were 46 % of a step with every node in one process);
- while a subscription of another process is matched as well (another worker, `topic echo`),
  the publish goes to DDS as without this module, which delivers it to every reader, ours
  included: each reader hears a message once, by one path (so the orchestrator uses this
  only with every node in one process: in any other layout the recorder's process reads
  every topic from the others, and every publish goes to DDS anyway). The matched counts
  are read when asked (`get_subscription_count`, the readiness check) and every REFRESH_S
  by the worker, not at each publish: a reader that matches in mid-mission hears the
  messages from at most REFRESH_S later;
- a message from another process (a node of another worker, an impostor) is delivered as
  before.

A subscription's same-process messages can go to another callback than its DDS ones
(`local`: the recorder's is a list's append, written in batches from an `after_drain`
hook), and several subscriptions of a topic can share one (`SHARED`: the mission nodes'
InputFanout decodes a message once for all of them).

Deliveries run from a queue that the bus drains from its own zero-period timer: a node's
callback never runs inside another node's callback (a publish from a callback only queues),
and a long chain of deliveries (a lockstep mission runs as one) returns to the executor
every DRAIN_BUDGET_S and goes on from the timer, so the process's other timers and its stop
command still run. `hold()` keeps the deliveries queued until its block ends and drains them
there: the realtime tick holds each node's step, so its messages are handed over as soon as
that step is done (a node later in the tick then reads them as the newer value, and steps
with the one before: local_world.realtime_inputs).
"""

from __future__ import annotations

import time
from collections import defaultdict, deque
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile

from uav_msgs_py.topics import ros_name
from uav_sim.ros.transport.qos_profiles import reader_profile

DRAIN_BUDGET_S = 0.01  # a drain this long returns to the executor (timers, stop) and resumes after
REFRESH_S = 0.1  # how often the worker reads the publishers' matched counts again (refresh)
_CHECK_EVERY = 32  # deliveries between two looks at the clock
TAKE_BURST = 256  # samples a DDS callback takes from its reader's backlog before it returns to the executor
IDLE_SKIP = 16  # callbacks without a look at the backlog after one found it empty

Callback = Callable[[bytes], None]
SHARED: Any = object()  # raw_subscription(local=SHARED): its messages reach it through another's reader


class IntraProcess:
    """The intra-process hand-over of one process (one per worker)."""

    def __init__(self, budget_s: float = DRAIN_BUDGET_S):
        self.budget_s = budget_s
        self._topics: dict[str, TopicReaders] = defaultdict(TopicReaders)  # topic -> its same-process readers
        self.shared: dict[Any, Any] = {}  # objects this process's endpoints share (mission_node's input fan-outs)
        self._publishers: list[IntraProcessPublisher] = []
        self._hooks: list[Callable[[], None]] = []
        self._queue: deque[tuple[list[Callback], bytes]] = deque()  # (the topic's readers, a message)
        self._draining = False
        self._held = 0
        self._batched = 0
        self._resume = None
        self._armed = False  # the timer is due to drain
        self.delivered = 0  # messages handed over in the process
        self.written = 0  # messages written to DDS (a reader in another process was matched)
        self.resumes = 0  # drains that ran out of budget and went on from the executor

    # --- endpoints --------------------------------------------------------------------------
    def subscription(self, node: Node, msg_type: type, topic: str, callback: Callback, qos: QoSProfile,
                     local: Callback | None = None) -> Any:
        """A raw subscription: same-process messages handed to `local` (default: callback;
        SHARED: to a reader another subscription registered for it), the others to callback
        through DDS."""
        readers = self._topics[topic]
        readers.subscriptions += 1
        if local is not SHARED:
            readers.callbacks.append(callback if local is None else local)
        self._timer_on(node)
        return prompt_subscription(node, msg_type, topic, callback, qos)

    def publisher(self, node: Node, msg_type: type, topic: str, qos: QoSProfile) -> IntraProcessPublisher:
        self._timer_on(node)
        pub = IntraProcessPublisher(self, node.create_publisher(msg_type, ros_name(topic), qos), self._topics[topic])
        self._publishers.append(pub)
        return pub

    def _timer_on(self, node: Node) -> None:
        if self._resume is None:  # the drain timer (made cancelled: reset() arms it)
            self._resume = node.create_timer(0.0, self._on_resume)
            self._resume.cancel()

    def stats(self) -> dict[str, int]:
        """What the process handed over and wrote to DDS, and how often a drain resumed (for reports)."""
        return {"delivered": self.delivered, "written": self.written, "resumes": self.resumes}

    # --- delivery ---------------------------------------------------------------------------
    def publish(self, pub: IntraProcessPublisher, data: bytes) -> None:
        readers = pub.readers
        if not readers.callbacks or pub.matched > readers.subscriptions:  # a reader in another process
            pub.pub.publish(data)  # Fast DDS delivers to every reader, ours included
            self.written += 1
        else:
            self._queue.append((readers.callbacks, data))
            if not self._draining and not self._held and not self._armed:
                self._armed = True  # drained from the executor, once the publishing callback is over
                self._resume.reset()

    def refresh(self) -> None:
        """Read every publisher's matched-subscription count again (the worker does, every
        REFRESH_S: a reader of another process that matches later, `topic echo`, gets the
        messages from then on over DDS)."""
        for pub in self._publishers:
            pub.refresh()

    def after_drain(self, hook: Callable[[], None]) -> None:
        """Call `hook` whenever a drain has handed its queue over (or run out of budget), but
        inside batch(): once, when it ends."""
        self._hooks.append(hook)

    @contextmanager
    def batch(self) -> Iterator[None]:
        """The drains of the block (a realtime tick's, one a node) run the after_drain hooks
        once, at its end."""
        self._batched += 1
        try:
            yield
        finally:
            self._batched -= 1
        if not self._batched and not self._draining:
            for hook in self._hooks:
                hook()
            if self._queue and not self._held:
                self._drain()

    @contextmanager
    def hold(self) -> Iterator[None]:
        """Queue the deliveries of the block; hand them over when it ends."""
        self._held += 1
        try:
            yield
        finally:
            self._held -= 1
        if not self._held and not self._draining and self._queue:
            self._drain()  # a safe point: the block's callbacks are over

    def _drain(self) -> None:
        queue = self._queue
        self._draining = True
        n = 0
        try:
            deadline = time.perf_counter() + self.budget_s
            check_at = _CHECK_EVERY
            while queue:
                while queue:
                    readers, data = queue.popleft()
                    for callback in readers:
                        callback(data)
                    n += len(readers)
                    if n >= check_at:
                        check_at = n + _CHECK_EVERY
                        if time.perf_counter() > deadline:
                            break
                if not self._batched:
                    for hook in self._hooks:  # they may publish: then the loop goes on
                        hook()
                if time.perf_counter() > deadline:
                    break
        finally:
            self._draining = False
            self.delivered += n
        if queue and not self._armed:
            self.resumes += 1
            self._armed = True
            self._resume.reset()

    def _on_resume(self) -> None:
        self._resume.cancel()
        self._armed = False
        if not self._draining and not self._held:
            self._drain()


class TopicReaders:
    """The same-process subscriptions of a topic and the callbacks that hand its messages to them."""

    __slots__ = ("callbacks", "subscriptions")

    def __init__(self) -> None:
        self.callbacks: list[Callback] = []
        self.subscriptions = 0  # DDS subscriptions in this process (a callback may serve several)


class IntraProcessPublisher:
    """A DDS publisher whose same-process readers get its bytes handed over."""

    __slots__ = ("bus", "pub", "readers", "matched")

    def __init__(self, bus: IntraProcess, pub: Any, readers: TopicReaders):
        self.bus, self.pub = bus, pub
        self.readers = readers  # the bus's, for the topic: readers made later are in it too
        # subscriptions matched in DDS, read when asked and every REFRESH_S, not at every
        # publish (rclpy's call was 4 % of a realtime step's CPU)
        self.matched = 0

    def publish(self, data: bytes) -> None:
        self.bus.publish(self, data)

    def refresh(self) -> None:
        self.matched = self.pub.get_subscription_count()

    def get_subscription_count(self) -> int:
        self.refresh()
        return self.matched

_BUS: IntraProcess | None = None


def enable(budget_s: float = DRAIN_BUDGET_S) -> IntraProcess:
    """Turn intra-process delivery on for the nodes made after this call (the worker does)."""
    global _BUS
    _BUS = IntraProcess(budget_s)
    return _BUS


def bus() -> IntraProcess | None:
    return _BUS


def prompt_subscription(node: Node, msg_type: type, topic: str, callback: Callback, qos: QoSProfile) -> Any:
    """A raw DDS subscription that takes every sample waiting in its reader when one is handed over.

    Why: the executor takes one sample per subscription per wait, and the reader's KEEP_LAST
    history is shared by every writer of the (keyless) topic. A second process flooding a
    topic (thousands of messages a second) filled it faster than one take a wait emptied it,
    and pushed the owner's samples out before they were taken: a reliable writer does not
    resend what a reader has acknowledged. Taking the whole backlog at once (up to
    TAKE_BURST, then back to the executor; after a look that found nothing waiting, the next
    IDLE_SKIP callbacks do not look) keeps the history near empty, and the history is
    READER_DEPTH deep (qos_profiles.reader_profile) for the bursts the process is late to
    take; what is lost then is only a flood beyond the process's CPU (docs/security.md)."""
    holder: list[Any] = []
    idle = [0]  # callbacks left before the next look at the backlog

    def on_message(data: bytes) -> None:
        callback(data)
        if idle[0]:  # an empty take costs about 20 us: after one, look again only every IDLE_SKIP
            idle[0] -= 1
            return
        sub = holder[0]
        handle, kind = sub.handle, sub.msg_type
        for taken in range(TAKE_BURST):
            with handle:
                got = handle.take_message(kind, True)
            if got is None:
                if not taken:  # nothing was waiting: no flood here now
                    idle[0] = IDLE_SKIP
                return
            callback(got[0])

    holder.append(node.create_subscription(msg_type, ros_name(topic), on_message, reader_profile(qos), raw=True))
    return holder[0]


def raw_subscription(node: Node, msg_type: type, topic: str, callback: Callback, qos: QoSProfile,
                     local: Callback | None = None) -> Any:
    """A subscription to the serialized messages of `topic` (intra-process when enabled: then
    the same-process ones go to `local`, if given, e.g. a list's append, and callback hears DDS);
    it takes its reader's backlog promptly (prompt_subscription)."""
    if _BUS is None:
        return prompt_subscription(node, msg_type, topic, callback, qos)
    return _BUS.subscription(node, msg_type, topic, callback, qos, local)


def raw_publisher(node: Node, msg_type: type, topic: str, qos: QoSProfile) -> Any:
    """A publisher of serialized messages on `topic` (intra-process when enabled)."""
    if _BUS is None:
        return node.create_publisher(msg_type, ros_name(topic), qos)
    return _BUS.publisher(node, msg_type, topic, qos)


def batched() -> AbstractContextManager:
    """bus().batch() when intra-process delivery is on, else nothing."""
    return nullcontext() if _BUS is None else _BUS.batch()


def held() -> AbstractContextManager:
    """bus().hold() when intra-process delivery is on, else nothing."""
    return nullcontext() if _BUS is None else _BUS.hold()
