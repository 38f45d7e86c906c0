"""Kinematic consistency of neighbour messages, exact senders, second publishers (pure: no ROS).

A genuine consensus message agrees with its sender's previous one: xi_k is within the bound
of xi_{k-1} + dt xi'_{k-1} (docs/DESIGN.md, "Kinematic consistency of neighbour messages").
The engine's own trajectories must never be rejected; interleaved forgeries always are.
"""

from __future__ import annotations

import struct
from functools import cache

import numpy as np
import pytest

from conftest import PAPER
from uav_msgs_py import cdr
from uav_msgs_py import validation as v
from uav_msgs_py.topics import XI_NAMES


@cache
def _engine(variant: str, draw: int | None):
    from uav_sim.config.draws import draw_scenarios
    from uav_sim.config.scenario import parse_scenario
    from uav_sim.config.variants import load_variant
    from uav_sim.engine.inproc import run

    if draw is None:
        s, _ = load_variant(PAPER, variant)
    else:
        doc, meta = draw_scenarios(11, draw + 1, sizes=(4, 8))[draw]
        s = parse_scenario(doc, meta["name"])
    return run(s, variant if draw is None else "custom")


def _messages(tr):
    """Every sender's (xi, xi') stream of the run: each UAV's estimate and the VL's reference."""
    yield from ((tr.xi[:, i], tr.dxi[:, i]) for i in range(tr.scenario.n))
    yield tr.xi_c, tr.dxi_c


def _limits(tr) -> v.KinematicLimits:
    from uav_sim.core.step_rules import kinematic_limits

    return kinematic_limits(tr.scenario)


CASES = [("traditional", None), ("no_ref", None), ("ref_pd", None), ("proposed", None),
         ("leader_follower", None), ("custom", 0), ("custom", 1), ("custom", 2)]


@pytest.mark.slow
@pytest.mark.parametrize("variant, draw", CASES)
def test_genuine_engine_trajectories_are_never_rejected(variant, draw):
    tr = _engine(variant, draw)
    lim = _limits(tr)
    for xi, dxi in _messages(tr):
        track = v.KinematicTrack(lim)
        verdicts = [track.check(k, xi[k], dxi[k]) for k in range(len(xi))]
        assert verdicts.count(None) == len(xi), f"{variant}/{draw}: genuine messages rejected"
        # a repeat of the same message (the same step heard twice) is no jump either
        assert track.check(len(xi) - 1, xi[-1], dxi[-1]) is None


@pytest.mark.slow
@pytest.mark.parametrize("gap", [2, 5, 30])
def test_lost_messages_are_bridged_by_the_bound(gap):
    """Realtime loss: the next message heard, `gap` steps on, is still consistent."""
    tr = _engine("proposed", None)
    lim = _limits(tr)
    for xi, dxi in _messages(tr):
        track = v.KinematicTrack(lim)
        assert all(track.check(k, xi[k], dxi[k]) is None for k in range(0, len(xi), gap))


OFF_XI = np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
OFF_DXI = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.slow
@pytest.mark.parametrize("off_xi, off_dxi", [(OFF_XI, OFF_DXI), (OFF_XI, 0 * OFF_DXI), (0 * OFF_XI, OFF_DXI)])
def test_interleaved_forgeries_are_rejected_and_genuine_ones_kept(off_xi, off_dxi):
    """5 s of forged uav_2 messages, 0.5 m / 0.3 m/s off, each step before or after the real one."""
    tr = _engine("proposed", None)
    xi, dxi = tr.xi[:, 1], tr.dxi[:, 1]
    track = v.KinematicTrack(_limits(tr))
    forged_verdicts, genuine_verdicts = [], []
    for k in range(len(xi)):
        forging = 100 <= k < 600
        if forging and k % 2:
            forged_verdicts.append(track.check(k, xi[k] + off_xi, dxi[k] + off_dxi))
        genuine_verdicts.append(track.check(k, xi[k], dxi[k]))
        if forging and not k % 2:
            forged_verdicts.append(track.check(k, xi[k] + off_xi, dxi[k] + off_dxi))
        if forging and k % 5 == 0:  # one step ahead of the real one
            forged_verdicts.append(track.check(k + 1, xi[k + 1] + off_xi, dxi[k + 1] + off_dxi))
    assert set(forged_verdicts) == {"kinematic"} and len(forged_verdicts) == 600
    assert set(genuine_verdicts) == {None}


def test_a_reconnected_uav_may_turn_fast_but_moves_by_its_own_rate():
    """Cut off for 1 s and reconnected, a UAV's rate jumps 3 m/s in a step (kappa times its
    disagreement, seen in a lockstep kill-and-respawn): genuine, as its position follows its rate."""
    track = v.KinematicTrack(v.KinematicLimits(dt=0.01, accel=19.6))
    x, d = np.array([1.278, 0, 5.904, 0, 0, 0]), np.array([0.6, 0, 3.0, 0, 0, 0])
    assert track.check(299, x, d) is None
    d2 = d + np.array([0, 0, 3.0, 0, 0, 0])
    assert track.check(300, x + 0.01 * d2, d2) is None
    assert track.check(301, x + 0.01 * d2 + 0.01 * d2 + 0.5, d2) == "kinematic"  # but not jump


def test_the_first_message_after_a_reset_or_a_long_silence_seeds_the_track():
    lim = v.KinematicLimits(dt=0.01, accel=10.0)
    track = v.KinematicTrack(lim)
    assert track.check(3, np.zeros(6), np.zeros(6)) is None
    assert track.check(4, np.full(6, 2.0), np.zeros(6)) == "kinematic"  # a 2 m jump in one step
    track.reset()  # a respawn, a rejoin, a neighbour back from a drop
    assert track.check(4, np.full(6, 2.0), np.zeros(6)) is None
    assert track.check(5 + lim.max_gap, np.full(6, 9.0), np.zeros(6)) is None  # silent for longer than max_gap
    assert "kinematic" in v.REASONS


def _step_rules():
    from uav_sim.core.step_rules import StepRules

    class Host:
        def __getattr__(self, name):
            return lambda *a, **k: None

    class Log:
        def mark(self, *a):
            pass

    rules = StepRules(Host(), "uav_1", mode="lockstep", steps=100, dt=0.01, dt_ns=10_000_000, received_log=Log())
    rules.add_input("/uav_2/consensus", "uav_2")
    rules.check_kinematics("/uav_2/consensus", v.KinematicLimits(dt=0.01, accel=10.0))
    rules.clock_k = 50
    return rules


def test_step_rules_reject_and_count_a_jump_and_reseed_after_a_drop():
    rules = _step_rules()
    topic, z = "/uav_2/consensus", np.zeros(6)
    rules.accept(topic, (0, (z, z, z), None), 0)
    rules.accept(topic, (1, (z + 0.5, z, z), None), 0)  # forged: 0.5 m off
    rules.accept(topic, (1, (z, z, z), None), 0)
    assert rules.rejected[topic] == {"kinematic": 1} and rules.received[topic] == 2
    rules.drop(2, {"uav_2"})
    rules.accept(topic, (30, (z + 3.0, z, z), None), 0)  # back after a respawn, far from where it was
    assert rules.rejected[topic] == {"kinematic": 1} and rules.received[topic] == 3


def test_a_forgery_heard_before_the_owners_first_message_cannot_seed_the_track():
    """Seeded with the step-0 estimate everyone knows, the track rejects a forged first message
    (0.5 m off) and takes the owner's; unseeded, the forgery would have become the track."""
    topic, z = "/uav_2/consensus", np.zeros(6)
    unseeded = _step_rules()
    unseeded.accept(topic, (0, (z + 0.5, z, z), None), 0)  # the forger is first
    unseeded.accept(topic, (0, (z, z, z), None), 0)  # the owner's step 0: now the one rejected
    assert unseeded.rejected[topic] == {"kinematic": 1}
    seeded = _step_rules()
    seeded.check_kinematics(topic, v.KinematicLimits(dt=0.01, accel=10.0), (z, z))
    seeded.accept(topic, (0, (z + 0.5, z, z), None), 0)
    seeded.accept(topic, (0, (z, z, z), None), 0)
    seeded.accept(topic, (1, (z, z, z), None), 0)
    assert seeded.rejected[topic] == {"kinematic": 1} and seeded.received[topic] == 2


# --- frame_id: exactly the owner's name, no trailing bytes ---------------------------------

def _with_frame_id(raw: bytes, length: int) -> bytes:
    """A uav_2 consensus message whose frame_id string is `raw` with CDR length word `length`."""
    good = cdr.VectorWriter("uav_2", XI_NAMES, (6, 6, 6)).encode(0, np.zeros(6), np.zeros(6), np.zeros(6))
    origin = 4 + 8  # encapsulation, stamp
    n_old = struct.unpack_from("<I", good, origin)[0]
    old_end = origin + 4 + n_old
    new_end = origin + 4 + len(raw)
    pad_old, pad_new = (-old_end) % 4, (-new_end) % 4
    rest = good[old_end + pad_old:]
    # keep the 8-byte alignment of the doubles: the body after the string starts on a 4-byte boundary
    # in both layouts; when its 8-alignment differs the arrays' padding moves, so only lengths that keep
    # (new_end + pad_new) % 8 == (old_end + pad_old) % 8 are used here
    assert (new_end + pad_new - origin) % 8 == (old_end + pad_old - origin) % 8
    return good[:origin] + struct.pack("<I", length) + raw + b"\0" * pad_new + rest


@pytest.mark.parametrize("raw, length", [
    (b"uav_2\0\0", 7),  # "uav_2\0": a NUL inside the name
    (b"uav_2\0abcdef\0", 13),  # trailing bytes after a NUL
    (b"uav_2X", 6),  # no terminating NUL: the last byte is not part of the name
])
def test_frame_id_must_be_exactly_the_owner(raw, length):
    data = _with_frame_id(raw, length)
    try:
        sender, *_ = cdr.VectorReader()(data)
    except cdr.CdrError:
        return  # refused as malformed: never reaches the algorithms
    assert v.check_sender(sender, b"uav_2") == "unexpected_sender"


def test_the_owner_itself_passes():
    data = _with_frame_id(b"uav_2\0", 6)
    sender, *_ = cdr.VectorReader()(data)
    assert v.check_sender(sender, b"uav_2") is None
    assert v.check_sender(b"uav_2\0", b"uav_2") == "unexpected_sender"
    assert v.check_sender("uav_2\0", "uav_2") == "unexpected_sender"


# --- a second publisher on a UAV input topic: unhealthy, with the reason at the top ----------

def _report(node: str, extra: dict[str, int]) -> dict:
    return {"node": node, "role": "uav", "health": {"healthy": True, "reasons": []}, "extra_publishers": extra}


def test_a_second_publisher_makes_the_run_unhealthy_with_the_reason_on_top():
    from uav_sim.app.graph import node_health, run_health
    from uav_sim.core.health import Health

    reports = [_report("uav_1", {"/uav_2/consensus": 1}), _report("uav_3", {})]
    nodes = node_health(reports)
    assert not nodes["uav_1"].healthy and nodes["uav_3"].healthy
    for offline in (Health(), Health(False, ("formation error 3.1 m > 0.5 m",))):
        h = run_health(offline, reports)
        assert not h.healthy
        assert h.reasons[0].startswith("second publisher on /uav_2/consensus")
    assert run_health(Health(), [_report("uav_1", {}), _report("uav_3", {})]).healthy


def test_a_killed_nodes_topics_get_no_allowance_for_a_second_publisher():
    """A respawn's standby stands in from the start: a node does not count it (mission_node), so any
    extra publisher a node reports on a killed UAV's topics is one more than the owner and its standby."""
    from uav_sim.app.graph import run_health
    from uav_sim.core.health import Health

    h = run_health(Health(), [_report("uav_5", {"/uav_4/consensus": 1})])
    assert not h.healthy and h.reasons[0].startswith("second publisher on /uav_4/consensus (1 besides")
