"""Scoring trusts only what the nodes would trust: read_bag, score and load_bag check every recorded message.

A clean lockstep bag is recorded once; a copy gets bad messages mixed in (wrong sizes, NaN, huge values,
forged and wrong senders, steps out of range, a second message for a step already filled). The copy
must give the clean bag's metrics exactly, and count each rejection under its topic and reason.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from conftest import LINE3, reaped
from uav_msgs_py.topics import LEADER_NODE
from uav_sim.analysis.metrics import METRIC_KEYS

pytestmark = [pytest.mark.ros, pytest.mark.slow]  # the clean bag is recorded by the ROS graph

STORE = get_typestore(Stores.ROS2_JAZZY)
JOINT = "sensor_msgs/msg/JointState"
ODOM = "nav_msgs/msg/Odometry"
CONS = "/uav_2/consensus"
STATE = "/uav_1/state"
REF = "/leader/reference"


@pytest.fixture(scope="module")
def clean_bag(tmp_path_factory) -> Path:
    """A lockstep bag of the 3-UAV mission, recorded by the ROS graph as today's code writes it."""
    from uav_sim.cli import main

    runs = tmp_path_factory.mktemp("runs")
    bag = runs / "line3"
    with reaped(runs):
        assert main(["run", "--mode", "lockstep", "--config", str(LINE3), "--variant", "ref_pd", "--set",
                     "duration=2.0", "--bag", str(bag), "--json"]) == 0
    result = json.loads((runs / "line3.run" / "result.json").read_text())
    assert result["bag_rejected"] == {}  # the run record carries the counts: none in a clean run
    return bag


def _stamp_ns(msg) -> int:
    """A message's header stamp, a Clock's time; -1 for a message with neither (a marker array)."""
    stamp = msg.header.stamp if hasattr(msg, "header") else getattr(msg, "clock", None)
    return -1 if stamp is None else stamp.sec * 10**9 + stamp.nanosec


def _stamp(t_ns: int):
    Time = STORE.types["builtin_interfaces/msg/Time"]
    return Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)  # floor: a negative time has sec < 0


def joint(frame_id: str, t_ns: int, values: list[float], rates: list[float] | None = None) -> bytes:
    """A serialized JointState vector (value / rate / acceleration in position / velocity / effort)."""
    Header = STORE.types["std_msgs/msg/Header"]
    rates = values if rates is None else rates
    msg = STORE.types[JOINT](header=Header(stamp=_stamp(t_ns), frame_id=frame_id), name=[],
                             position=np.array(values, dtype=float), velocity=np.array(rates, dtype=float),
                             effort=np.array(rates, dtype=float))
    return bytes(STORE.serialize_cdr(msg, JOINT))


def odometry_like(raw: bytes, x: float) -> bytes:
    """A recorded Odometry with its x position replaced (same sender, same stamp)."""
    msg = STORE.deserialize_cdr(raw, ODOM)
    msg.pose.pose.position.x = x
    return bytes(STORE.serialize_cdr(msg, ODOM))


def odometry_framed(raw: bytes, frame_id: str, child_frame_id: str) -> bytes:
    """A recorded Odometry with other frame ids (same values, same stamp)."""
    msg = STORE.deserialize_cdr(raw, ODOM)
    msg.header.frame_id, msg.child_frame_id = frame_id, child_frame_id
    return bytes(STORE.serialize_cdr(msg, ODOM))


def mixed_copy(clean: Path, dst: Path, extra: list[tuple[str, int, bytes]],
               drop: tuple[str, int] | Callable[[str, int], bool] | None = None) -> Path:
    """The clean bag rewritten with the project's writer, `extra` (topic, log time ns, bytes) mixed in
    and the message of (topic, stamp) `drop` left out (or those for which drop(topic, stamp) is true)."""
    from uav_sim.records.splitbag import SplitBagWriter, Topic

    dropped = drop if callable(drop) else lambda topic, t: (topic, t) == drop
    with AnyReader([clean], default_typestore=STORE) as reader:
        conns = reader.connections
        messages = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()
                    if not dropped(c.topic, _stamp_ns(reader.deserialize(raw, c.msgtype)))]
        topics = {c.topic: Topic(c.topic, c.msgtype, c.msgdef.data, c.digest, []) for c in conns}
    w = SplitBagWriter(dst, split_s=100.0)
    for t in topics.values():
        w.add_topic(t)
    for topic, t_ns, data in sorted(messages + extra, key=lambda m: m[1]):  # stable: ties keep clean-first order
        w.write(topic, t_ns, data)
    w.close()
    for f in clean.iterdir():
        if not f.name.endswith((".mcap", "metadata.yaml")):
            shutil.copy(f, dst / f.name)  # scenario.yaml: the bag scores on its own
    return dst


def bad_messages(clean: Path) -> tuple[list[tuple[str, int, bytes]], dict[str, dict[str, int]]]:
    """The bad messages, and what read_bag must count of them (topic -> reason -> n)."""
    from uav_sim.config.scenario import load_scenario

    s = load_scenario(clean / "scenario.yaml")
    dt_ns, K = int(round(s.dt * 1e9)), s.steps
    k = 50 * dt_ns
    with AnyReader([clean], default_typestore=STORE) as reader:
        conn = next(c for c in reader.connections if c.topic == STATE)
        state_raw = [bytes(raw) for _, t, raw in reader.messages(connections=[conn])][1]  # step 1
        cons = next(c for c in reader.connections if c.topic == CONS)
        # the log time of the owner's step 50: its stamp, or later if it reached the recorder late
        logged_50 = next(t for c, t, raw in reader.messages(connections=[cons])
                         if _stamp_ns(reader.deserialize(raw, c.msgtype)) == k)
    six = [0.1] * 6
    before = k - 1  # logged before the step's real message: a rejection must not use up the step
    extra = [
        (CONS, before, joint("uav_2", k, [0.1] * 5)),  # the 5-element message of the issue
        (CONS, before, joint("uav_2", k, [math.nan] + six[1:])),
        (CONS, before, joint("uav_2", k, [1e30] + six[1:])),
        (CONS, before, joint("uav_2\0", k, six)),  # forged: a trailing NUL is not uav_2
        (CONS, before, joint("uav_3", k, six)),  # another UAV's name on uav_2's topic
        (CONS, before, joint("uav_2", (K + 5) * dt_ns, six)),  # after the mission's last step
        (CONS, 0, joint("uav_2", -dt_ns, six)),  # before its first
        (CONS, logged_50 + 1, joint("uav_2", k, [5.0] * 6)),  # a second message for step 50: the first wins
        (STATE, dt_ns - 1, odometry_like(state_raw, math.inf)),  # step 1, logged just before the real one
        (STATE, dt_ns - 1, odometry_framed(state_raw, "uav_1", "uav_1")),  # the pose not in world
        (STATE, dt_ns - 1, odometry_framed(state_raw, "world", "uav_2")),  # another UAV's state on uav_1's topic
        (REF, before, joint(LEADER_NODE, k, [0.0] * 7)),
    ]
    rejected = {CONS: {"wrong_size": 1, "non_finite": 1, "out_of_bounds": 1, "unexpected_sender": 2,
                       "future_step": 1, "before_start": 1, "duplicate_step": 1},
                STATE: {"non_finite": 1, "wrong_frame": 1, "unexpected_sender": 1}, REF: {"wrong_size": 1}}
    return extra, rejected


@pytest.fixture(scope="module")
def mixed_bag(clean_bag, tmp_path_factory) -> tuple[Path, dict]:
    extra, rejected = bad_messages(clean_bag)
    return mixed_copy(clean_bag, tmp_path_factory.mktemp("mixed") / "line3", extra), rejected


def test_a_bag_from_before_this_change_still_loads_and_rejects_nothing(clean_bag):
    from uav_sim.records.bagio import read_bag

    r = read_bag(clean_bag)
    assert r.rejected == {}
    assert all(c == r.scenario.steps + 1 for c in r.counts.values())


def _as_before_the_body_twist(clean: Path, dst: Path) -> Path:
    """The clean bag as the recorder wrote it before the body-twist convention: each state with
    its sender in both frame ids and the world velocity and Euler rates in its twist, and no
    convention in metadata.yaml's custom_data."""
    import yaml

    from uav_msgs_py.fields import odometry_to_state

    def legacy(raw: bytes) -> bytes:
        msg = STORE.deserialize_cdr(raw, ODOM)
        s = odometry_to_state(msg)
        msg.header.frame_id = msg.child_frame_id
        lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
        lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = s[3:6].tolist() + s[9:12].tolist()
        return bytes(STORE.serialize_cdr(msg, ODOM))

    with AnyReader([clean], default_typestore=STORE) as reader:
        states = [(c.topic, t, legacy(bytes(raw))) for c, t, raw in reader.messages()
                  if c.topic.endswith("/state")]
    out = mixed_copy(clean, dst, states, drop=lambda topic, _: topic.endswith("/state"))
    meta = yaml.safe_load((out / "metadata.yaml").read_text())
    meta["rosbag2_bagfile_information"]["custom_data"] = None
    (out / "metadata.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return out


def test_a_bag_with_the_world_twist_of_before_loads_with_the_same_states(clean_bag, tmp_path):
    """Bags recorded before the body-twist convention still load: the same states, the same metrics."""
    from uav_sim.analysis.bag_score import score_bag
    from uav_sim.records.bagio import read_bag

    old = _as_before_the_body_twist(clean_bag, tmp_path / "old")
    a, b = read_bag(clean_bag), read_bag(old)
    assert b.rejected == {}
    np.testing.assert_array_equal(a.pos, b.pos)
    np.testing.assert_allclose(a.state, b.state, rtol=0, atol=1e-12)
    clean, before = score_bag(clean_bag), score_bag(old)
    for key in METRIC_KEYS:
        assert before[key] == pytest.approx(clean[key], abs=1e-12), key
    new = yaml_custom_data(clean_bag)
    assert new == {"uav_formation.odometry_twist": "body"}


def yaml_custom_data(bag: Path):
    import yaml

    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]


def test_bad_messages_are_counted_per_topic_and_reason(mixed_bag):
    from uav_sim.records.bagio import read_bag

    bag, rejected = mixed_bag
    r = read_bag(bag)
    assert r.rejected == rejected
    assert r.skipped == {t: sum(v.values()) for t, v in rejected.items()}
    assert all(c == r.scenario.steps + 1 for c in r.counts.values())  # every step filled once


def test_mixed_in_bad_messages_leave_the_arrays_and_metrics_of_the_clean_bag(clean_bag, mixed_bag):
    from uav_sim.analysis.bag_score import score_bag
    from uav_sim.analysis.frames import load_bag
    from uav_sim.records.bagio import read_bag

    bag, _ = mixed_bag
    a, b = read_bag(clean_bag), read_bag(bag)
    for name in ("state", "r_d", "xi", "zeta", "xi_r", "xi_c", "dxi_c", "ddxi_c", "c_a", "qp_status"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    clean, mixed = score_bag(clean_bag), score_bag(bag)
    assert {k: clean[k] for k in METRIC_KEYS} == {k: mixed[k] for k in METRIC_KEYS}
    assert clean["health"] == mixed["health"] and mixed["bag_rejected"] == mixed_bag[1]
    fa, fb = load_bag(clean_bag), load_bag(bag)
    assert {k: fa.metrics[k] for k in METRIC_KEYS} == {k: fb.metrics[k] for k in METRIC_KEYS}
    assert fb.rejected == mixed_bag[1] and fa.rejected == {}


def _forgeries(clean: Path, topic: str, steps: range, dx: float, dv: float) -> list[tuple[str, int, bytes]]:
    """Well-formed messages under the owner's exact name, `dx` and `dv` off its own estimate and rate at
    each step, each logged 1 ns before the owner's message of its step (so a reader meets it first)."""
    with AnyReader([clean], default_typestore=STORE) as reader:
        conn = next(c for c in reader.connections if c.topic == topic)
        genuine = [(t, reader.deserialize(raw, conn.msgtype)) for _, t, raw in reader.messages(connections=[conn])]
    out = []
    for t, msg in genuine:
        st = msg.header.stamp
        k = (st.sec * 10**9 + st.nanosec) // 10_000_000
        if k in steps:
            out.append((topic, t - 1, joint(msg.header.frame_id, st.sec * 10**9 + st.nanosec,
                                            list(msg.position + dx), list(msg.velocity + dv))))
    return out


def test_interleaved_forgeries_are_caught_by_their_kinematics_and_the_metrics_stay_clean(clean_bag, tmp_path):
    """The forgery of the issue, replayed into a bag: every step from 20 to 120 of uav_2's consensus
    (and the leader's reference) comes first from a second publisher, 0.5 m and 0.3 m/s off the
    owner's own values. Sender, size, bounds and step are all valid; only the kinematic check (the
    nodes' second line) can tell. Plus one stamped 60 steps ahead and logged at the start: a track
    it seeded would turn the owner's own steps away."""
    from uav_sim.analysis.bag_score import score_bag
    from uav_sim.records.bagio import read_bag

    extra = _forgeries(clean_bag, CONS, range(20, 121), 0.5, 0.3) + _forgeries(clean_bag, REF, range(20, 121), 0.5, 0.3)
    extra.append((CONS, 5 * 10_000_000 + 1, joint("uav_2", 65 * 10_000_000, [9.0] * 6, [0.0] * 6)))
    bag = mixed_copy(clean_bag, tmp_path / "forged", extra)
    a, b = read_bag(clean_bag), read_bag(bag)
    assert b.rejected == {CONS: {"kinematic": 102}, REF: {"kinematic": 101}}
    for name in ("xi", "xi_c", "dxi_c"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    clean, forged = score_bag(clean_bag), score_bag(bag)
    assert {k: clean[k] for k in METRIC_KEYS} == {k: forged[k] for k in METRIC_KEYS}
    # without the kinematic check the first message of each step would have won: the forgery
    from uav_sim.records import bagio

    bagio_tracks = bagio.kinematic_tracks
    try:
        bagio.kinematic_tracks = lambda *_: {}
        unchecked = read_bag(bag)
    finally:
        bagio.kinematic_tracks = bagio_tracks
    off = np.abs(unchecked.xi[20:121, 1] - a.xi[20:121, 1]).max(axis=1)
    assert np.median(off) == pytest.approx(0.5) and off[65 - 20] > 5.0  # and step 65 would be the 9.0 one


def test_score_of_the_mixed_bag_exits_0_with_the_clean_metrics_and_the_counts(clean_bag, mixed_bag, capsys):
    from conftest import run_cli

    bag, rejected = mixed_bag
    clean = run_cli(["score", clean_bag, "--json"], capsys)
    mixed = run_cli(["score", bag, "--json"], capsys)
    assert clean.code == 0 and mixed.code == 0, mixed.err
    assert {k: clean.record[k] for k in METRIC_KEYS} == {k: mixed.record[k] for k in METRIC_KEYS}
    assert mixed.record["bag_rejected"] == rejected and clean.record["bag_rejected"] == {}
    assert mixed.record["healthy"] is True  # a rejection is counted, not a failure
    table = run_cli(["score", bag], capsys)
    assert table.code == 0 and "bag_rejected" in table.out


def test_report_of_the_mixed_bag_exits_0(mixed_bag, tmp_path, capsys):
    from conftest import run_cli

    r = run_cli(["report", mixed_bag[0], "--out", tmp_path / "report"], capsys)
    assert r.code == 0, r.err
    assert (tmp_path / "report" / "report.md").is_file()


@pytest.mark.parametrize("value, reason", [(math.nan, "non_finite"), (1e30, "out_of_bounds")])
def test_a_step_the_owner_sent_only_a_bad_value_for_is_there_as_nan(clean_bag, tmp_path, value, reason):
    """A run that blew up: the owner's own garbage leaves the step NaN (unhealthy), not the bag incomplete."""
    from uav_sim.records.bagio import read_bag

    s = read_bag(clean_bag).scenario
    k = 60 * int(round(s.dt * 1e9))
    extra = [(CONS, k, joint("uav_2", k, [value] + [0.1] * 5))]
    r = read_bag(mixed_copy(clean_bag, tmp_path / "bag", extra, drop=(CONS, k)))
    assert r.rejected == {CONS: {reason: 1}} and r.nonfinite == {CONS: [60]}
    assert np.isnan(r.xi[60, 1]).all() and not np.isnan(r.xi[59, 1]).any()


def test_a_step_the_owner_sent_only_a_jumping_estimate_for_is_there_as_nan(clean_bag, tmp_path):
    """A consensus that blew up jumps: a step whose only message fails the kinematic check is NaN
    (the run is unhealthy), not a missing step that leaves the bag incomplete."""
    from uav_sim.records.bagio import read_bag

    s = read_bag(clean_bag).scenario
    k = 60 * int(round(s.dt * 1e9))
    extra = [(CONS, k, joint("uav_2", k, [40.0] * 6))]  # within bounds, 40 m off its own last estimate
    r = read_bag(mixed_copy(clean_bag, tmp_path / "bag", extra, drop=(CONS, k)))
    assert r.rejected == {CONS: {"kinematic": 1}} and r.nonfinite == {CONS: [60]}
    assert np.isnan(r.xi[60, 1]).all() and not np.isnan(r.xi[61, 1]).any()


def test_a_step_only_a_foreign_sender_filled_leaves_the_bag_incomplete(clean_bag, tmp_path):
    from uav_sim.records.bagio import BagError, read_bag

    s = read_bag(clean_bag).scenario
    k = 60 * int(round(s.dt * 1e9))
    bag = mixed_copy(clean_bag, tmp_path / "bag", [(CONS, k, joint("uav_3", k, [0.1] * 6))], drop=(CONS, k))
    with pytest.raises(BagError, match=f"{CONS} has {s.steps} of {s.steps + 1} steps"):
        read_bag(bag)


# --- a fault's gap: a UAV that did not publish some steps (records.gaps) --------------------
GAP = (60, 119)  # uav_2, the middle UAV of the line: steps a rejoin after a pause skipped


@pytest.fixture(scope="module")
def gapped_bag(clean_bag, tmp_path_factory) -> Path:
    """The clean bag without uav_2's messages of steps GAP (every topic of uav_2), unmarked."""
    from uav_sim.config.scenario import load_scenario

    dt_ns = int(round(load_scenario(clean_bag / "scenario.yaml").dt * 1e9))
    first, last = GAP[0] * dt_ns, GAP[1] * dt_ns
    return mixed_copy(clean_bag, tmp_path_factory.mktemp("gapped") / "line3", [],
                      drop=lambda topic, t: topic.startswith("/uav_2/") and first <= t <= last)


@pytest.fixture(scope="module")
def marked_bag(gapped_bag, tmp_path_factory) -> Path:
    from uav_sim.records.gaps import write_gaps

    bag = tmp_path_factory.mktemp("marked") / "line3"
    shutil.copytree(gapped_bag, bag)
    write_gaps(bag, {"uav_2": [GAP]})
    return bag


def test_a_gap_the_recorder_did_not_mark_leaves_the_bag_incomplete(gapped_bag):
    from uav_sim.records.bagio import BagError, read_bag

    with pytest.raises(BagError, match="incomplete bag: /uav_2/"):
        read_bag(gapped_bag)


def test_a_marked_gap_is_scored_over_the_uavs_that_flew_every_step(clean_bag, marked_bag):
    from uav_sim.analysis.bag_score import score_record, survivors
    from uav_sim.analysis.metrics import min_separation, score_scenario
    from uav_sim.records.bagio import read_bag

    r, clean = read_bag(marked_bag), read_bag(clean_bag)
    assert r.lost == {1} and r.gaps == {"uav_2": [GAP]}
    assert np.isnan(r.state[GAP[0]:GAP[1] + 1, 1]).all() and not np.isnan(r.state[:, [0, 2]]).any()
    got = score_record(r)
    s, keep = survivors(clean.scenario, {1})
    want = score_scenario(s, clean.t, clean.pos[:, keep], clean.r_d[:, keep], clean.xi_r, clean.xi_c, clean.dxi_c,
                          clean.ddxi_c, clean.qp_status)
    assert {k: got[k] for k in METRIC_KEYS if k not in ("min_separation_m", "separation_ok")} == \
           {k: want[k] for k in METRIC_KEYS if k not in ("min_separation_m", "separation_ok")}
    # the separation counts uav_2 while it flew: the line's nearest pairs are uav_1-2 and uav_2-3
    everyone = clean.pos.copy()
    everyone[GAP[0]:GAP[1] + 1, 1] = np.nan
    assert got["min_separation_m"] == min_separation(everyone, absent_ok=True) < want["min_separation_m"]
    assert got["scored_uavs"] == 2 and got["gaps"] == {"uav_2": [list(GAP)]}
    assert math.isfinite(got["final_task_error_per_uav_m"][1])  # it flew to the end


def test_score_report_and_load_bag_read_a_marked_bag_offline(marked_bag, tmp_path, capsys):
    from conftest import run_cli
    from uav_sim.analysis.bag_score import score_bag
    from uav_sim.analysis.frames import load_bag

    want = score_bag(marked_bag)
    r = run_cli(["score", marked_bag, "--json"], capsys)
    assert r.code == 0, r.err
    assert {k: r.record[k] for k in METRIC_KEYS} == {k: want[k] for k in METRIC_KEYS}
    assert r.record["gaps"] == {"uav_2": [list(GAP)]} and r.record["scored_uavs"] == 2
    frames = load_bag(marked_bag)
    assert {k: frames.metrics[k] for k in METRIC_KEYS} == {k: want[k] for k in METRIC_KEYS}
    assert frames.gaps == {"uav_2": [GAP]}
    assert frames.uavs.loc[(frames.uavs.uav == 2) & frames.uavs.x.isna()].shape[0] == GAP[1] - GAP[0] + 1
    rep = run_cli(["report", marked_bag, "--out", tmp_path / "report"], capsys)
    assert rep.code == 0, rep.err


@pytest.mark.parametrize("text, message", [
    ("uav_9: [[60, 119]]", "not a UAV of the bag's scenario"),
    ("uav_2: [[119, 60]]", "first <= last"),
])
def test_a_bad_gaps_file_is_one_line_and_exit_2(marked_bag, tmp_path, capsys, text, message):
    from conftest import run_cli

    bag = tmp_path / "line3"
    shutil.copytree(marked_bag, bag)
    (bag / "gaps.yaml").write_text(text)
    r = run_cli(["score", bag], capsys)
    assert r.code == 2 and message in r.err and len(r.err.strip().splitlines()) == 1, r.err


def test_a_bag_in_which_every_uav_has_a_gap_says_so_in_one_line(marked_bag, tmp_path, capsys):
    from conftest import run_cli
    from uav_sim.records.gaps import write_gaps

    bag = tmp_path / "line3"
    shutil.copytree(marked_bag, bag)
    write_gaps(bag, {f"uav_{i}": [GAP] for i in (1, 2, 3)})
    r = run_cli(["score", bag], capsys)
    assert r.code == 2 and "every UAV has a gap" in r.err and len(r.err.strip().splitlines()) == 1, r.err
