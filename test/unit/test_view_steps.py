"""The formation view's step assembly: which steps can be drawn, and from which values."""

from uav_sim.analysis.view_steps import StepAssembler

KEYS = ("a", "b", "c")


def feed(asm: StepAssembler, key: str, steps, value=None) -> list:
    out = []
    for k in steps:
        out += asm.add(key, k, (key, k) if value is None else value)
    return out


def test_a_step_is_drawn_once_every_key_has_its_value():
    asm = StepAssembler(KEYS, every=10)
    assert asm.add("a", 0, 1) == [] and asm.add("b", 0, 2) == []
    assert asm.add("c", 0, 3) == [(0, {"a": 1, "b": 2, "c": 3})]
    assert asm.pending == 0


def test_lockstep_waits_for_a_slow_key_until_its_node_is_dropped():
    asm = StepAssembler(KEYS, every=10)  # no staleness: a slow node is waited for
    feed(asm, "a", range(0, 30, 10))
    feed(asm, "b", range(0, 30, 10))
    assert feed(asm, "c", [0]) == [(0, {"a": ("a", 0), "b": ("b", 0), "c": ("c", 0)})]
    assert asm.pending == 2
    drawn = asm.drop(["c"])
    assert [k for k, _ in drawn] == [10, 20] and all(v["c"] == ("c", 0) for _, v in drawn)


def test_realtime_draws_a_silent_key_where_it_was_once_it_is_stale():
    asm = StepAssembler(KEYS, every=10, stale_steps=50)
    feed(asm, "c", [0, 10])
    drawn = []
    for k in range(0, 90, 10):
        drawn += feed(asm, "a", [k]) + feed(asm, "b", [k])
    # c is stale once the newest step is more than 50 past its last (10): at 70
    assert [k for k, _ in drawn] == [0, 10, 20, 30, 40, 50, 60, 70, 80]
    assert all(v["c"] == ("c", 10) for k, v in drawn if k > 10)


def test_a_key_heard_again_before_a_step_is_whole_fills_that_step_from_before_its_silence():
    """A respawned UAV's first value (670) can arrive before another UAV's value of an
    earlier step (660): the earlier step must still be drawn, from where the UAV was."""
    asm = StepAssembler(KEYS, every=10, stale_steps=50)
    for k in range(0, 400, 10):
        feed(asm, "a", [k]), feed(asm, "b", [k]), feed(asm, "c", [k])
    drawn = []
    for k in range(400, 660, 10):
        drawn += feed(asm, "a", [k]) + feed(asm, "b", [k])
    drawn += feed(asm, "a", [660])  # b's 660 is late
    drawn += feed(asm, "c", [670])  # c is back
    drawn += feed(asm, "b", [660])
    assert [k for k, _ in drawn] == list(range(400, 670, 10))
    assert all(v["c"] == ("c", 390) for _, v in drawn)
    assert feed(asm, "a", [670]) == [] and feed(asm, "b", [670]) == [(670, {"a": ("a", 670), "b": ("b", 670),
                                                                             "c": ("c", 670)})]
    assert asm.pending == 0


def test_a_key_never_heard_is_waited_for():
    asm = StepAssembler(KEYS, every=10, stale_steps=50)
    for k in range(0, 200, 10):
        assert feed(asm, "a", [k]) + feed(asm, "b", [k]) == []  # nothing to draw c from
    assert asm.pending == 20


def test_a_resumed_keys_backlog_of_drawn_steps_leaves_nothing_pending():
    """A paused UAV, once stale, is drawn where it was; when it resumes it publishes the
    steps it missed at once. Those steps were drawn already: they must not wait again."""
    asm = StepAssembler(KEYS, every=10, stale_steps=50)
    for k in range(0, 100, 10):
        feed(asm, "c", [k])
    drawn = []
    for k in range(0, 150, 10):
        drawn += feed(asm, "a", [k]) + feed(asm, "b", [k])
    assert [k for k, _ in drawn] == list(range(0, 100, 10))  # 100..140 wait for c (last heard at 90)
    for k in range(150, 300, 10):  # c is stale once 150 is heard: every step is drawn from its 90
        drawn += feed(asm, "a", [k]) + feed(asm, "b", [k])
    assert [k for k, _ in drawn] == list(range(0, 300, 10))
    assert feed(asm, "c", range(100, 300, 10)) == []  # the backlog, every step of it drawn already
    assert asm.pending == 0


def test_a_stale_key_heard_again_is_waited_for_at_the_steps_after():
    asm = StepAssembler(KEYS, every=10, stale_steps=50)
    feed(asm, "c", [0])
    for k in range(0, 100, 10):
        feed(asm, "a", [k]), feed(asm, "b", [k])
    assert feed(asm, "c", [90]) == []  # c is back (90 was drawn from its value of 0)
    assert feed(asm, "a", [100]) + feed(asm, "b", [100]) == []  # 100 now waits for c
    assert feed(asm, "c", [100]) == [(100, {"a": ("a", 100), "b": ("b", 100), "c": ("c", 100)})]


def test_a_silent_keys_gap_outlives_a_moment_with_no_step_pending():
    """The recorder's stream of the other UAVs can lag a respawned one's by more than the
    staleness (a CI run: uav_4's 710 came in before anyone's 640). Its first value then
    completes its own step, with nothing else pending; the steps the others are still to
    bring must be drawn from where it was, not wait for it."""
    asm = StepAssembler(KEYS, every=10, stale_steps=50)
    for k in range(0, 400, 10):
        feed(asm, "a", [k]), feed(asm, "b", [k]), feed(asm, "c", [k])
    drawn = []
    for k in range(400, 640, 10):  # c silent after 390
        drawn += feed(asm, "a", [k]) + feed(asm, "b", [k])
    drawn += feed(asm, "c", [710])  # c is back, ahead of a's and b's 640..700
    assert asm.pending == 0
    for k in range(640, 720, 10):
        drawn += feed(asm, "a", [k]) + feed(asm, "b", [k])
    assert sorted(k for k, _ in drawn) == list(range(400, 720, 10))
    assert all(v["c"] == ("c", 390) for k, v in drawn if k < 710)
    assert asm.pending == 0
