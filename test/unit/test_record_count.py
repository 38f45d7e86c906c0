"""What the recorder counts as an owner's message (records.bag_checks.check_serialized): the rules
read_bag applies, on the serialized bytes, so a second publisher can neither fill a topic's count
nor stand in for a step its owner did not send; and the readers' history depth (uav_msgs_py.qos)."""

from __future__ import annotations

import numpy as np
import pytest

from uav_msgs_py import cdr
from uav_msgs_py.qos import READER_DEPTH, QosSpec, qos_for, reader_qos
from uav_msgs_py.topics import XI_NAMES
from uav_sim.records.bag_checks import check_serialized, kind_of

DT_NS = 10_000_000
K = 300


def _vector(sender: str = "uav_2", k: int = 3, n: int = 6, value: float = 0.1, stamp_ns: int | None = None) -> bytes:
    writer = cdr.VectorWriter(sender, XI_NAMES[:n], (n, n, n))
    return writer.encode(k * DT_NS if stamp_ns is None else stamp_ns, *(np.full(n, value),) * 3)


def _check(data: bytes, kind: str = "consensus", filled: frozenset[int] = frozenset()) -> tuple[str | None, int]:
    return check_serialized(data, kind, b"uav_2", DT_NS, K, filled.__contains__)


@pytest.mark.parametrize(("data", "reason"), [
    (_vector(), None),
    (_vector(sender="uav_9"), "unexpected_sender"),
    (_vector(sender="uav_2\0"), "unexpected_sender"),
    (_vector(stamp_ns=-2**31 * 10**9), "before_start"),
    (_vector(k=K + 1), "future_step"),
    (_vector(n=5), "wrong_size"),
    (_vector(value=float("nan")), "non_finite"),
    (_vector(value=1e30), "out_of_bounds"),
    (_vector()[:60], "wrong_size"),
])
def test_a_consensus_message_counts_only_as_read_bag_would_take_it(data, reason):
    assert _check(data)[0] == reason


def test_a_step_counts_once():
    assert _check(_vector(k=3), filled=frozenset({3})) == ("duplicate_step", 3)
    assert _check(_vector(k=4), filled=frozenset({3})) == (None, 4)


def test_a_state_message_is_checked_as_a_state():
    writer = cdr.OdometryWriter("uav_2")
    assert _check(writer.encode(5 * DT_NS, np.zeros(12)), "state") == (None, 5)
    assert _check(writer.encode(5 * DT_NS, np.full(12, np.nan)), "state")[0] == "non_finite"


def test_topic_kinds():
    assert kind_of("/uav_3/state") == "state" and kind_of("/uav_1/consensus") == "consensus"
    assert kind_of("/leader/correction") == "leader_correction"
    assert kind_of("/diagnostics") is None and kind_of("/uav_1/other") is None


def test_readers_hold_a_deep_history_whatever_their_writers_offer():
    spec = qos_for("/uav_2/consensus", 300)
    assert spec.depth < READER_DEPTH
    assert reader_qos(spec) == QosSpec(spec.history, READER_DEPTH, spec.reliability, spec.durability)
    deep = qos_for("/uav_2/consensus", 50_000)
    assert reader_qos(deep) == deep  # never shallower than the writer's
    keep_all = QosSpec("keep_all", 1, "reliable", "volatile")
    assert reader_qos(keep_all) == keep_all
