"""The gaps a fault leaves in a bag (records.gaps): which short topics a recorder accepts as a
node's absence, the file that marks them, and reading it back with hostile contents."""

from __future__ import annotations

import numpy as np
import pytest

from uav_sim.records.gaps import (
    GAPS_FILE,
    MIN_SKIP_STEPS,
    accepted_gaps,
    dropped_topic_done,
    held_or_bad,
    is_skip,
    missing_ranges,
    read_gaps,
    write_gaps,
)

K = 400


def held_except(*ranges: tuple[int, int], steps: int = K + 1) -> bytearray:
    held = bytearray(b"\x01" * steps)
    for a, b in ranges:
        held[a:b + 1] = bytes(b - a + 1)
    return held


def naive_ranges(held) -> list[tuple[int, int]]:
    out, start = [], None
    for k, h in enumerate(held):
        if not h and start is None:
            start = k
        if h and start is not None:
            out.append((start, k - 1))
            start = None
    if start is not None:
        out.append((start, len(held) - 1))
    return out


def test_missing_ranges_agree_with_a_step_by_step_scan_on_random_patterns():
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(1, 60))
        held = rng.random(n) < rng.uniform(0.0, 1.0)
        assert missing_ranges(held) == naive_ranges(held)
        assert missing_ranges(bytearray(held.astype(np.uint8).tobytes())) == naive_ranges(held)


def test_a_rejoin_shaped_gap_is_a_skip_and_lost_messages_are_not():
    assert is_skip(held_except((100, 100 + MIN_SKIP_STEPS - 1)))  # a rejoin after a pause
    assert is_skip(held_except((10, 200), (250, 320)))
    assert not is_skip(held_except((100, 100 + MIN_SKIP_STEPS - 2)))  # shorter: lost messages
    assert not is_skip(held_except((10, 200), (300, 301)))  # one long gap does not excuse a short one
    assert not is_skip(held_except((300, K)))  # its last step never came: not (yet) a rejoin
    assert not is_skip(held_except())  # nothing missing is no gap


def test_a_recorder_accepts_the_gaps_of_dropped_nodes_and_realtime_skips_only():
    owner = {f"/uav_{i}/{k}": f"uav_{i}" for i in (1, 2, 3) for k in ("state", "consensus")}
    owner["/leader/reference"] = "leader"
    held = {t: held_except() for t in owner}
    for k in ("state", "consensus"):
        held[f"/uav_1/{k}"] = held_except((300, K))  # killed at step 300
        held[f"/uav_2/{k}"] = held_except((120, 269))  # rejoined at 270 after a pause
    held["/uav_3/state"] = held_except((5, 7))  # three messages the recorder never got
    held["/leader/reference"] = held_except((0, 100))
    assert accepted_gaps(held, owner, {"uav_1"}, realtime=True) == {"uav_1": [(300, K)], "uav_2": [(120, 269)]}
    # lockstep: its clock waits for every step, so nothing but a drop is ever a gap
    assert accepted_gaps(held, owner, {"uav_1"}, realtime=False) == {"uav_1": [(300, K)]}
    held["/uav_2/consensus"] = held_except((120, 269), (300, 302))
    assert "uav_2" not in accepted_gaps(held, owner, set(), realtime=True)  # not every short topic is a skip
    # a node's gap is the steps missing on any of its topics
    held["/uav_2/consensus"] = held_except((100, 269))
    assert accepted_gaps(held, owner, set(), realtime=True)["uav_2"] == [(100, 269)]


def test_gaps_round_trip_through_the_file_and_no_gaps_write_none(tmp_path):
    write_gaps(tmp_path, {})
    assert not (tmp_path / GAPS_FILE).exists() and read_gaps(tmp_path) == {}
    gaps = {"uav_4": [(600, 699)], "uav_1": [(300, 449), (800, 900)]}
    write_gaps(tmp_path, gaps)
    assert read_gaps(tmp_path) == gaps


@pytest.mark.parametrize(("text", "message"), [
    ("[1, 2]", "not a mapping"),
    ("uav_1: 3", "not a list of \\[first, last\\]"),
    ("uav_1: [[5, 2]]", "not \\[first <= last\\]"),
    ("uav_1: [[-1, 2]]", "not \\[first <= last\\]"),
    ("uav_1: [[1, 2, 3]]", "not a list of \\[first, last\\]"),
    ("uav_1: [[1, 2]]\nuav_1: [[3, 4]]", "given twice"),
    ("a0: &a0 [[1, 2], [1, 2], [1, 2], [1, 2], [1, 2], [1, 2], [1, 2], [1, 2], [1, 2], [1, 2]]\n"
     + "".join(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9)), "aliases are expanded"),
    ("uav_1: " + "[" * 5000 + "]" * 5000, "nested deeper"),
    (": : :", "invalid YAML"),
])
def test_a_hostile_gaps_file_is_one_line_of_error(tmp_path, text, message):
    (tmp_path / GAPS_FILE).write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        read_gaps(tmp_path)
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


def test_a_gap_no_fault_explains_makes_the_run_unhealthy():
    from uav_sim.app.graph import unexplained_gaps
    from uav_sim.core.health import Health

    gaps = {"uav_1": [[300, 449]], "uav_4": [[600, 1200]], "uav_5": [[700, 760]]}
    reports = [{"node": "uav_1", "rejoins_after_pause": 1}, {"node": "uav_5", "rejoins_after_pause": 0}]
    h = unexplained_gaps(Health(), gaps, reports, dropped={}, killed={"uav_4"})
    assert not h.healthy and h.reasons == ("uav_5 did not publish steps 700-760 and no fault explains it",)
    reports[1]["rejoins_after_pause"] = 1  # it says it rejoined (a pause, or a process starved that long)
    assert unexplained_gaps(Health(), gaps, reports, dropped={}, killed={"uav_4"}) == Health()
    assert unexplained_gaps(Health(False, ("r",)), {}, [], {}, set()) == Health(False, ("r",))
    # a respawned uav_4 that the clock gave up on before it rejoined: its gap is the kill's, but the run is not healthy
    given_up = [{"node": "uav_4", "source_events": [[700, "uav_4", "given up"]]}]
    h = unexplained_gaps(Health(), {"uav_4": [[600, 1200]]}, given_up, {"uav_4": 600}, {"uav_4"}, ["uav_4"])
    assert h == Health(False, ("uav_4 was respawned and did not rejoin: the clock gave up on it at step 700",))
    # realtime: the mission ended before the new process was up (no event at all), or it rejoined
    h = unexplained_gaps(Health(), {"uav_4": [[400, 3000]]}, [{"node": "uav_4"}], {}, {"uav_4"}, ["uav_4"])
    assert h == Health(False, ("uav_4 was respawned and did not rejoin: the mission ended before it was up",))
    back = [{"node": "uav_4", "source_events": [[1424, "uav_4", "rejoined"]]}]
    assert unexplained_gaps(Health(), {"uav_4": [[400, 1423]]}, back, {}, {"uav_4"}, ["uav_4"]) == Health()


def test_a_node_the_clock_dropped_with_no_fault_makes_the_run_unhealthy():
    """A loaded machine or a --node-timeout too short for it: the clock drops nodes that nobody
    faulted, the others step without their inputs, and the record says so first."""
    from uav_sim.app.graph import unexplained_gaps
    from uav_sim.core.health import Health

    dropped = {"virtual_leader": 0, "uav_1": 0, "uav_4": 700}
    h = unexplained_gaps(Health(), {}, [], dropped, {"uav_4"}, [], faulted={"uav_4"}, node_timeout_s=0.1)
    assert h == Health(False, ("the clock dropped 2 node(s) with no fault injected (uav_1 at step 0, ...): it sent "
                               "nothing within --node-timeout 0.1 s",))
    assert unexplained_gaps(Health(), {}, [], {"uav_4": 600}, {"uav_4"}, [], faulted={"uav_4"}) == Health()
    assert unexplained_gaps(Health(), {}, [], {"uav_2": 300}, set(), [], faulted=None) == Health()  # not asked


def test_min_separation_counts_each_pair_at_the_steps_where_both_flew():
    from uav_sim.analysis.metrics import min_separation

    rng = np.random.default_rng(3)
    for _ in range(50):
        pos = rng.normal(size=(30, 4, 3))
        absent = rng.random((30, 4)) < 0.3
        pos[absent] = np.nan
        want = min((np.linalg.norm(pos[k, i] - pos[k, j]) for k in range(30) for i in range(4) for j in range(i + 1, 4)
                    if not (absent[k, i] or absent[k, j])), default=np.inf)
        assert min_separation(pos, absent_ok=True) == pytest.approx(want, rel=1e-12)
        assert np.isnan(min_separation(pos)) == bool(absent.any())  # without absent_ok a NaN is a blown-up run


def test_a_respawned_nodes_topic_is_done_only_with_its_last_step():
    """Else the bag could close before a respawned node's last messages came (its final error NaN)."""
    assert dropped_topic_done(held_except((300, K)))  # killed at 300: all it will send
    assert dropped_topic_done(held_except((0, K)))  # dropped before it sent anything
    assert not dropped_topic_done(held_except((300, 349), (380, K)))  # back at 350, 379 the newest yet
    assert dropped_topic_done(held_except((300, 349)))  # back at 350 and through the last step


def test_health_sees_a_gapped_uav_pass_too_close():
    """A UAV scored apart (a gap) still counts for the separation floor at the steps it flew."""
    from conftest import LINE3
    from uav_sim.config.scenario import load_scenario
    from uav_sim.core.health import assess

    s = load_scenario(LINE3)
    steps = 50
    state = np.zeros((steps, 3, 12))
    state[:, :, 0] = [0.0, 5.0, 10.0]  # 5 m apart on a line
    state[30, 1, 0] = 0.05  # uav_2 passes 0.05 m from uav_1 at step 30 ...
    state[10:20, 1] = np.nan  # ... after a gap
    keep = [0, 2]
    args = (state[:, keep], state[:, keep, :3], np.zeros((steps, 2, 6)))
    assert assess(s, *args, uav_ids=keep).healthy  # the scored UAVs alone never came close
    h = assess(s, *args, uav_ids=keep, everyone=state)
    assert not h.healthy and any("uav_1 and uav_2 0.05 m apart" in r for r in h.reasons), h.reasons


def test_a_topic_whose_missing_steps_the_owner_sent_bad_values_for_is_complete():
    """A run that blew up: the recorder must not wait for good values that never come (the mission timed
    out on it); a step with no message at all still keeps the topic short."""
    held = held_except((60, 62))
    assert held_or_bad(held, {60, 61, 62}) and held_or_bad(held, {59, 60, 61, 62})
    assert not held_or_bad(held, {60, 62})  # nothing came for 61
    assert held_or_bad(held_except(), set())
