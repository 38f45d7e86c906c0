"""What a standby keeps of its inputs (core.held_inputs): as little as a rejoin reads, in arrival order."""

from __future__ import annotations

from uav_sim.core.held_inputs import HeldInputs


def test_realtime_keeps_the_newest_two_of_each_topic():
    held = HeldInputs(lockstep=False, rejoin_step=400)
    for k in range(50):
        held.keep("/a", k, b"a%d" % k)
        if k % 2:
            held.keep("/b", k, b"b%d" % k)
    assert held.seen == 75
    assert held.drain() == [("/a", b"a48"), ("/a", b"a49"), ("/b", b"b47"), ("/b", b"b49")]
    assert held.drain() == []


def test_lockstep_keeps_the_step_before_the_rejoin_and_later_in_arrival_order():
    held = HeldInputs(lockstep=True, rejoin_step=10)
    for k in (3, 8, 9, 11, 10, 9):  # late and out of order: kept as they came
        held.keep("/a", k, b"%d" % k)
    assert held.drain() == [("/a", b"9"), ("/a", b"11"), ("/a", b"10"), ("/a", b"9")]
