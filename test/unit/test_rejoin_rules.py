"""The rejoin paths of the step rules (core.step_rules), without ROS: a respawned node the clock
gives up on again at its rejoin step, a newcomer left with no neighbour, and a realtime node
that resumes after a pause and rejoins instead of replaying its missed steps."""

from __future__ import annotations

import time

import numpy as np
import pytest

from uav_sim.core.process_tick import tick_all
from uav_sim.core.step_rules import PAUSE_REJOIN_STEPS, STALE_STEPS, StepRules

DT, DT_NS = 0.01, 10_000_000
R = 6  # the respawned uav_4's rejoin step


class Host:
    """A node's side of the rules: every call, in order. Like UavGroup.rejoin, rejoin raises
    when it is handed no neighbour at all."""

    def __init__(self):
        self.log: list = []

    def compute(self, k, inputs):
        self.log.append(("compute", k, {t: s for t, (s, _) in inputs.items()}))

    def publish_step(self, k):
        self.log.append(("publish", k))

    def publish_diagnostics(self, k):
        pass

    def rejoin(self, k, inputs):
        if not inputs:
            raise ValueError("a UAV rejoins from its neighbours' state, and none of them is there")
        self.log.append(("rejoin", k, {t: s for t, (s, _) in inputs.items()}))

    def on_sources_dropped(self, nodes):
        self.log.append(("dropped", set(nodes)))

    def on_sources_restored(self, nodes):
        self.log.append(("restored", set(nodes)))

    def warn(self, text):
        self.log.append(("warn", text))

    def calls(self, *kinds: str) -> list:
        return [e for e in self.log if e[0] in kinds]


def lockstep(name: str, inputs: dict[str, str], rejoin_at: dict | None = None) -> tuple[StepRules, Host]:
    host = Host()
    rules = StepRules(host, name, mode="lockstep", steps=40, dt=DT, dt_ns=DT_NS, received_log=None,
                      rejoin_at=rejoin_at)
    for topic, owner in inputs.items():
        rules.add_input(topic, owner)
    return rules, host


def clock(rules: StepRules, k: int) -> None:
    rules.on_clock(k * DT_NS)


# --- the respawn race (lockstep) --------------------------------------------------------
U2, U4 = "/uav_2/consensus", "/uav_4/consensus"  # inputs of uav_3
U3, U5 = "/uav_3/consensus", "/uav_5/consensus"  # inputs of uav_4 (the respawned node)


def test_a_rejoiner_the_clock_drops_again_at_its_rejoin_step_is_not_waited_for_by_its_neighbours():
    """The race: the restarted uav_4 is late for its rejoin step R (its first inputs or the clock's
    step R came from a writer that had not matched it yet), so the clock drops it again at R. Its
    neighbour uav_3 used to take it back at R+1 all the same, wait for its step R for ever, and
    be dropped by the clock in turn: every UAV then left uav_3 out, the newcomer included."""
    rules, host = lockstep("uav_3", {U2: "uav_2", U4: "uav_4"}, rejoin_at={"uav_4": R})
    clock(rules, 0)
    for s in range(1, 3):
        clock(rules, s)
        rules.accept(U2, (s - 1, None, None), 0)
        rules.accept(U4, (s - 1, None, None), 0)
    clock(rules, 3)  # uav_4 is killed before step 3
    rules.drop(3, {"uav_4"})
    for s in range(3, R + 1):
        rules.accept(U2, (s - 1, None, None), 0)
        clock(rules, s)
    assert rules.k == R
    rules.drop(R, {"uav_4"})  # the newcomer sent nothing for its rejoin step: the clock gives up on it
    clock(rules, R + 1)
    rules.accept(U2, (R, None, None), 0)
    assert rules.k == R + 1, "uav_3 waits for a node the clock no longer waits for"
    assert host.calls("compute")[-1] == ("compute", R + 1, {U2: R}) and host.calls("restored") == []
    assert "uav_4" in rules.dropped_sources and (R, "uav_4", "dropped") in rules.source_events


def test_the_re_drop_is_the_same_whichever_of_the_clock_and_the_notice_arrives_first():
    """The clock's step R+1 and its notice of step R come on two topics, in either order."""
    rules, host = lockstep("uav_3", {U2: "uav_2", U4: "uav_4"}, rejoin_at={"uav_4": R})
    clock(rules, 0)
    clock(rules, 1)
    rules.accept(U2, (0, None, None), 0)
    rules.drop(1, {"uav_4"})
    for s in range(2, R + 2):
        rules.accept(U2, (s - 1, None, None), 0)
        clock(rules, s)
    assert rules.k == R and host.calls("restored")  # restored on schedule, waiting for uav_4's step R
    rules.drop(R, {"uav_4"})
    assert rules.k == R + 1 and host.calls("compute")[-1] == ("compute", R + 1, {U2: R})
    assert "uav_4" in rules.dropped_sources


def test_a_newcomer_whose_neighbours_are_all_gone_waits_instead_of_rejoining_from_nobody():
    rules, host = lockstep("uav_4", {U3: "uav_3", U5: "uav_5"}, rejoin_at={"uav_4": R})
    rules.rejoin_state = "last state"
    clock(rules, R)
    rules.drop(R, {"uav_3", "uav_5"})  # every neighbour gone (two faults at once)
    assert rules.k == -1 and host.calls("rejoin") == [] and rules.rejoin_state == "last state"
    assert sum("no neighbour" in e[1] for e in host.calls("warn")) == 1
    clock(rules, R + 1)
    assert host.calls("rejoin") == [] and sum("no neighbour" in e[1] for e in host.calls("warn")) == 1


class BusHost(Host):
    """A host whose published steps go on a shared bus: (node, step)."""

    def __init__(self, name: str, bus: list):
        super().__init__()
        self.name, self.bus = name, bus

    def publish_step(self, k):
        super().publish_step(k)
        self.bus.append((self.name, k))


class MiniMission:
    """uav_3 - uav_4 - uav_5 in lockstep with a clock like ClockNode's: it waits for every node it
    still waits for, times out on the ones that cannot go on, drops them, says so to everyone
    (the nodes it holds out, as the notice on /_clock/dropped does) and goes on."""

    GRAPH = {"uav_3": ["uav_4"], "uav_4": ["uav_3", "uav_5"], "uav_5": ["uav_4"]}

    def __init__(self):
        self.bus: list = []
        self.nodes: dict[str, StepRules] = {}
        self.listening: dict[str, int] = {}  # node -> the first step it hears (a late match)
        for name in self.GRAPH:
            self.start(name)
        self.active, self.out, self.k = set(self.GRAPH), {}, -1

    def start(self, name: str, rejoin_state=None, hears_from: int = 0) -> None:
        rules = StepRules(BusHost(name, self.bus), name, mode="lockstep", steps=40, dt=DT, dt_ns=DT_NS,
                          received_log=None, rejoin_at={"uav_4": R})
        for nb in self.GRAPH[name]:
            rules.add_input(f"/{nb}/consensus", nb)
        rules.rejoin_state = rejoin_state
        self.nodes[name], self.listening[name] = rules, hears_from

    def deliver(self) -> None:
        while self.bus:
            sender, step = self.bus.pop(0)
            for name, rules in list(self.nodes.items()):
                if sender in self.GRAPH[name] and step >= self.listening[name]:
                    rules.accept(f"/{sender}/consensus", (step, None, None), 0)

    def published(self, k: int) -> set[str]:
        return {n for n, r in self.nodes.items() if r.k >= k}

    def tick(self, k: int) -> None:
        self.k = k
        if k == R:
            self.active.add("uav_4")  # the rejoiner's state of step R is awaited again
        for rules in list(self.nodes.values()):
            clock(rules, k)
            self.deliver()
        missing = self.active - self.published(k)
        if missing:  # the watchdog: nothing from them for node_timeout_s
            self.active -= missing
            self.out.update({n: k for n in missing})
            for rules in list(self.nodes.values()):
                rules.drop(k, set(self.out) - self.active)
                self.deliver()


def test_a_late_rejoiner_no_longer_brings_its_neighbours_down_and_never_rejoins_from_nobody():
    """The failure of one run in 25, deterministically: the newcomer hears nothing of step R-1
    (its neighbours' writers had not matched it within the clock's grace), so it cannot rejoin at
    R; before the fix the clock then dropped its neighbours too, and the newcomer rejoined from
    nobody: "a UAV rejoins from its neighbours' state, and none of them is there"."""
    m = MiniMission()
    for k in range(0, 3):
        m.tick(k)
    del m.nodes["uav_4"]  # killed before step 3
    for k in range(3, R - 1):
        m.tick(k)
    m.start("uav_4", rejoin_state="last state", hears_from=R)  # up, but its inputs' writers match late
    for k in range(R - 1, R + 4):
        m.tick(k)
    assert m.out == {"uav_4": R}, "the clock dropped the late newcomer's neighbours too"
    assert m.nodes["uav_3"].k == m.nodes["uav_5"].k == R + 3
    newcomer = m.nodes["uav_4"]
    assert newcomer.host.calls("rejoin") == [] and newcomer.k == -1  # it never rejoined from nobody
    # nor waits for a step its neighbours have flown past: out of the mission, done (its worker then
    # says so, and the mission ends instead of timing out on it)
    assert newcomer.done and newcomer.rejoin_state is None
    assert newcomer.source_events == [(R, "uav_4", "given up")]
    assert sum("gave up on it" in e[1] for e in newcomer.host.calls("warn")) == 1


def test_only_the_clock_giving_up_on_the_newcomer_at_or_after_its_rejoin_step_takes_it_out():
    """The notice of the kill itself (uav_4 out at the kill step, before R), or one naming other
    nodes, leaves the newcomer waiting for its rejoin step; the one at R takes it out."""
    rules, host = lockstep("uav_4", {U3: "uav_3", U5: "uav_5"}, rejoin_at={"uav_4": R})
    rules.rejoin_state = "last state"
    rules.drop(3, {"uav_4"})  # the kill's notice, heard late (the topic keeps its last notice)
    rules.drop(R, {"uav_3"})
    assert not rules.done and rules.rejoin_state == "last state"
    rules.drop(R, {"uav_3", "uav_4"})
    assert rules.done and rules.rejoin_state is None and rules.k == -1
    clock(rules, R + 1)
    assert host.calls("rejoin", "publish", "compute") == []


# --- catching up after a pause (realtime) -----------------------------------------------
class Ages:
    def mark(self, topic, step, us_after_due):
        pass


N3, N5 = "/uav_3/consensus", "/uav_5/consensus"


def realtime(pause_rejoin: bool = True) -> tuple[StepRules, Host]:
    """uav_4, realtime, started now with step 0 published; inputs from uav_3 and uav_5."""
    host = Host()
    rules = StepRules(host, "uav_4", mode="realtime", steps=400, dt=DT, dt_ns=DT_NS, received_log=Ages())
    rules.add_input(N3, "uav_3")
    rules.add_input(N5, "uav_5")
    rules.pause_rejoin = pause_rejoin
    rules.start_realtime(time.time())
    return rules, host


def hear(rules: StepRules, step: int, topics=(N3, N5)) -> None:
    for t in topics:
        rules.accept(t, (step, None, None), rules.t0_wall_ns + step * DT_NS)


def on_time(rules: StepRules, k: int) -> None:
    for s in range(1, k + 1):
        hear(rules, s - 1)
        tick_all([rules], s)


def test_a_node_resumed_far_behind_rejoins_at_the_due_step_instead_of_replaying():
    rules, host = realtime()
    on_time(rules, 5)
    for s in range(5, 105):  # stopped for a second: its neighbours flew on
        hear(rules, s)
    tick_all([rules], 106)
    assert host.calls("compute")[-1][1] == 5, "it flew its missed steps on old values"
    assert host.calls("rejoin") == [("rejoin", 106, {N3: 104, N5: 104})] and rules.k == 106
    assert rules.rejoins_after_pause == 1 and rules.catch_up_steps == 100
    assert (106, "uav_4", "rejoined") in rules.source_events
    assert [w for w in host.calls("warn") if "after a pause" in w[1]] == [
        ("warn", "100 steps behind after a pause: rejoined the mission at step 106 from its neighbours' state")]
    hear(rules, 106)
    tick_all([rules], 107)
    assert host.calls("compute")[-1] == ("compute", 107, {N3: 106, N5: 106})  # and on from there, step by step


def test_a_resumed_node_waits_one_tick_for_the_messages_held_while_it_was_stopped():
    rules, host = realtime()
    on_time(rules, 5)
    tick_all([rules], 106)  # its executor has not handed over what came in while it was stopped
    assert rules.k == 5 and host.calls("rejoin") == [] and host.calls("compute")[-1][1] == 5
    for s in range(5, 106):
        hear(rules, s)
    tick_all([rules], 107)
    assert host.calls("rejoin") == [("rejoin", 107, {N3: 105, N5: 105})]


def test_a_node_whose_inputs_lag_with_it_catches_up_step_by_step_after_one_tick():
    """A busy process: every node in it is late, its neighbours as much as itself."""
    rules, host = realtime()
    on_time(rules, 5)
    hear(rules, 5)
    tick_all([rules], 60)
    assert rules.k == 5  # one tick's wait: its inputs may be on their way
    tick_all([rules], 61)
    assert host.calls("rejoin") == [] and rules.k == 61 and rules.rejoins_after_pause == 0
    assert [e[1] for e in host.calls("compute")] == list(range(1, 62))


def test_a_resumed_node_with_every_neighbour_left_out_catches_up_instead_of_rejoining_from_nobody():
    """A rejoin reads the neighbours still in the sums; with none (all left out, on a starved
    machine), UavGroup.rejoin would have nothing to take (a ValueError that ended the worker)."""
    rules, host = realtime()
    on_time(rules, 5)
    for s in range(5, 105):
        hear(rules, s)
    rules.dropped_sources.update({"uav_3": 104, "uav_5": 104})  # left out, not heard again since
    tick_all([rules], 106)
    tick_all([rules], 107)
    assert host.calls("rejoin") == [] and rules.rejoins_after_pause == 0 and rules.k == 107


def test_a_starved_node_that_kept_ticking_catches_up_instead_of_rejoining():
    """Behind by twice PAUSE_REJOIN_STEPS with its inputs ahead, but it never went a tick without
    running: its vehicle flew every step, and its neighbours still hear it. A rejoin would throw
    away the steps it flew and leave a gap in the bag."""
    rules, host = realtime()
    on_time(rules, 5)
    due = 5
    while due - rules.k <= 2 * PAUSE_REJOIN_STEPS:  # each tick 2 steps late and only 1 step run
        due += 2
        hear(rules, due - 1)
        rules.tick(rules.k + 1, due)
    tick_all([rules], due + 1)
    assert host.calls("rejoin") == [] and rules.rejoins_after_pause == 0 and rules.k == due + 1


class FrozenMonotonic:
    """The step rules' `time` with a monotonic clock that moves only when told (a loaded machine can
    spend more than a period inside one tick, which would end the wait within it)."""

    def __init__(self):
        self.now = time.monotonic()

    def monotonic(self):
        return self.now

    def __getattr__(self, name):
        return getattr(time, name)


def test_a_node_behind_with_its_inputs_at_the_end_of_the_mission_still_finishes(monkeypatch):
    """The wall clock stops at the last step, so every tick's due step is the same there: the one
    tick's wait for held messages must end with that tick, or the node never finishes."""
    import uav_sim.core.step_rules as step_rules

    rules, host = realtime()
    on_time(rules, 5)  # then its inputs fall silent with it: none to rejoin from
    clock = FrozenMonotonic()
    monkeypatch.setattr(step_rules, "time", clock)
    tick_all([rules], rules.steps)
    assert not rules.done  # the one tick's wait
    clock.now += 2 * DT
    tick_all([rules], rules.steps)
    assert rules.done and rules.k == rules.steps and host.calls("rejoin") == []


def test_a_short_lag_and_a_node_that_cannot_rejoin_replay_as_before():
    rules, host = realtime()
    on_time(rules, 5)
    for s in range(5, 5 + PAUSE_REJOIN_STEPS):
        hear(rules, s)
    tick_all([rules], 5 + PAUSE_REJOIN_STEPS)  # PAUSE_REJOIN_STEPS behind: a lag its neighbours still wait out
    assert host.calls("rejoin") == [] and rules.k == 5 + PAUSE_REJOIN_STEPS
    assert PAUSE_REJOIN_STEPS >= STALE_STEPS, "a node rejoined before its neighbours had left it out"
    leader, lhost = realtime(pause_rejoin=False)
    on_time(leader, 5)
    for s in range(5, 105):
        hear(leader, s)
    tick_all([leader], 106)
    assert lhost.calls("rejoin") == [] and leader.k == 106 and leader.rejoins_after_pause == 0


# --- its neighbours take it back without a jump: UavGroups on the step rules ------------
class UavHost(Host):
    """UavNode without ROS: the UavGroup and LocalWorld it steps, and what it publishes."""

    def __init__(self, s, i: int, bus: list):
        from uav_sim.core.local_world import LocalWorld
        from uav_sim.core.wiring import uav_group, uav_wiring

        super().__init__()
        self.name, self.bus, self.n = f"uav_{i + 1}", bus, s.n
        self.wiring = wiring = uav_wiring(s, i)
        self.group, self.world = uav_group(s, wiring), LocalWorld(s, wiring)
        self.dxi: dict[int, np.ndarray] = {}  # step -> its consensus rate

    def _rows_of(self, nodes) -> set[int]:  # as UavNode's
        agents = [int(n.split("_")[1]) - 1 if n.startswith("uav_") else self.n for n in nodes]
        return {self.wiring.row_of(a) for a in agents if a in self.wiring.world}

    def on_sources_dropped(self, nodes):
        super().on_sources_dropped(nodes)
        self.group.drop(self._rows_of(nodes))

    def on_sources_restored(self, nodes):
        super().on_sources_restored(nodes)
        self.group.restore(self._rows_of(nodes))

    def compute(self, k, inputs):
        self.world.fill(k, self.group, inputs)
        self.world.step(self.group)

    def rejoin(self, k, inputs):
        self.world.fill(k, self.group, inputs)
        self.world.rejoin(self.group, self.group.veh.copy())

    def publish_step(self, k):
        g = self.group
        self.dxi[k] = g.dxi[0].copy()
        self.bus.append((k, f"/{self.name}/consensus", (g.xi[0].copy(), g.dxi[0].copy(), g.ddxi[0].copy())))
        self.bus.append((k, f"/{self.name}/maxdist", (g.zeta[0].copy(),)))
        self.bus.append((k, f"/{self.name}/state", (g.veh[0].copy(),)))


def fly_with_a_pause(s, paused: int, at: int, steps: int, pause_rejoin: bool) -> tuple[dict, StepRules]:
    """A realtime mission of s's UAVs, one process each, ticked on time but for UAV `paused`,
    stopped from step `at` for `steps` steps (its first tick after it runs before the messages
    held meanwhile are handed over: a timer overdue on SIGCONT); the leader publishes xi_r.
    The hosts, and the paused node's rules."""
    from uav_msgs_py.topics import LEADER_REFERENCE
    from uav_sim.core.step_rules import kinematic_limits

    bus: list = []
    hosts = [UavHost(s, i, bus) for i in range(s.n)]
    xi_r, dxi_r, ddxi_r = s.reference.sample(np.arange(s.steps + 1) * s.dt)
    t0 = time.time()
    nodes = []
    for h in hosts:
        r = StepRules(h, h.name, mode="realtime", steps=s.steps, dt=s.dt, dt_ns=DT_NS, received_log=Ages())
        for topic, (_, kind) in h.world.row_of_topic.items():
            r.add_input(topic, "virtual_leader" if topic == LEADER_REFERENCE else topic.split("/")[1])
            if kind == "consensus":
                r.check_kinematics(topic, kinematic_limits(s))
        r.pause_rejoin = pause_rejoin
        h.rules = r
        nodes.append(r)
    held: list = []
    for due in range(0, s.steps + 1):
        bus.append((due, LEADER_REFERENCE, (xi_r[due], dxi_r[due], ddxi_r[due])))
        stopped = at <= due < at + steps
        for i, r in enumerate(nodes):
            if due == 0:
                r.start_realtime(t0)
            elif not (i == paused and stopped):
                tick_all([r], due)
        for step, topic, payload in bus:
            for i, r in enumerate(nodes):
                if topic in r.inbox.owner:
                    (held if i == paused and stopped else [None]).append((step, topic, payload))
                    if not (i == paused and stopped):
                        r.accept(topic, (step, payload, None), r.t0_wall_ns + due * DT_NS)
        bus.clear()
        if due == at + steps:  # resumed: what came in while it was stopped is handed over after its first tick
            for step, topic, payload in held:
                nodes[paused].accept(topic, (step, payload, None), nodes[paused].t0_wall_ns + due * DT_NS)
    return {h.name: h for h in hosts}, nodes[paused]


def largest_rate_change(host: UavHost, steps: range) -> float:
    """The largest step-to-step change of a node's consensus rate dxi over these steps (any component)."""
    return max(float(np.abs(host.dxi[k] - host.dxi[k - 1]).max()) for k in steps)


@pytest.mark.slow
def test_the_neighbours_of_a_node_resumed_after_a_pause_take_it_back_gently_either_way():
    """The measure of docs/faults.md: the largest step-to-step change of the neighbour's consensus
    rate as the paused node returns. It is set by how far the neighbour drifted while cut off
    from the leader (uav_2's only link to it is uav_1), not by how uav_1 returns: measured 0.025
    m/s after the replay, 0.032 after the rejoin (which skips the burst of replayed steps)."""
    from conftest import LINE3
    from uav_sim.config.scenario import load_scenario

    s = load_scenario(LINE3)
    at, steps = 60, 60  # uav_1 (the leader-linked one) stopped 0.6 s from t = 0.6 s
    around = range(at + steps - 1, at + steps + 30)
    before, replayed = fly_with_a_pause(s, 0, at, steps, pause_rejoin=False)
    after, rejoined = fly_with_a_pause(s, 0, at, steps, pause_rejoin=True)
    assert replayed.rejoins_after_pause == 0 and rejoined.rejoins_after_pause == 1
    assert rejoined.k == replayed.k == s.steps
    assert [e for e in rejoined.source_events if e[2] == "rejoined"] == [(at + steps + 1, "uav_1", "rejoined")]
    jump_before = largest_rate_change(before["uav_2"], around)
    jump_after = largest_rate_change(after["uav_2"], around)
    print(f"uav_2's largest |d xi'| step to step as uav_1 returns: replay {jump_before:.4g}, rejoin {jump_after:.4g}")
    assert max(jump_before, jump_after) < 0.05
    assert all(not h.rules.rejected for h in after.values())  # its rejoined estimate passes their kinematic check


PAPER_NEIGHBOURS_OF_UAV_1 = ("uav_2", "uav_3", "uav_6")


def paper_return_jump() -> float:
    """The paper's uav_1 stopped 1 s at t = 6 s (pause-as-rejoin, realtime): the largest step-to-step
    change of any of its neighbours' consensus rate over the second after it is back."""
    from conftest import PAPER
    from uav_sim.config.scenario import load_scenario

    s = load_scenario(PAPER)
    at, steps = 600, 100
    hosts, rejoined = fly_with_a_pause(s, 0, at, steps, pause_rejoin=True)
    assert rejoined.rejoins_after_pause == 1
    for name in PAPER_NEIGHBOURS_OF_UAV_1:
        events = [e for e in hosts[name].rules.source_events if e[1] == "uav_1"]
        assert [e[2] for e in events] == ["dropped", "restored"] and events[1][0] == at + steps + 1, name
    return max(largest_rate_change(hosts[name], range(at + steps - 1, at + steps + 100))
               for name in PAPER_NEIGHBOURS_OF_UAV_1)


@pytest.mark.slow
def test_the_neighbours_fade_a_returning_uav_in_instead_of_taking_it_back_in_one_step(monkeypatch):
    """UavGroup.restore after a drop fades the neighbour's weight in over RESTORE_RAMP_TAUS / kappa
    (20 steps here). Measured: the neighbours' largest |d xi'| step to step in the second after
    uav_1 is back, 0.170 m/s with the neighbour at full weight at once (the old restore, which
    RESTORE_RAMP_TAUS = 0 gives to the bit), 0.039 with the fade. Before the UAVs cut off from the
    leader (uav_4-uav_5-uav_6 while uav_1 is away) put a lost neighbour's weight on their own
    rate, the period-2 mode of the rate feed-forward grew in them and uav_1 brought it back with
    it: 0.904 at once, 0.322 faded."""
    import uav_sim.core.agents as agents

    faded = paper_return_jump()
    monkeypatch.setattr(agents, "RESTORE_RAMP_TAUS", 0.0)
    at_once = paper_return_jump()
    print(f"neighbours' largest |d xi'| step to step as uav_1 returns: at once {at_once:.4g}, faded {faded:.4g}")
    assert at_once > 0.12 and faded < 0.05 and faded < at_once / 3


def test_a_restore_without_a_drop_fades_nothing_and_a_drop_fades_in_over_the_ramp():
    from conftest import PAPER
    from uav_sim.config.scenario import load_scenario
    from uav_sim.core.wiring import uav_group, uav_wiring

    s = load_scenario(PAPER)
    w = uav_wiring(s, 1)  # uav_2: its only neighbour is uav_1
    g = uav_group(s, w)
    assert g.ramp_steps == round(1.0 / (s.kappa * s.dt)) == 20
    row = w.row_of(0)
    g.restore({row})  # never dropped: nothing to fade (the fault-free run never restores)
    assert not g._ramp.any()
    g.drop({row})
    g.restore({row})
    assert g._ramp.max() == 1
    zeros = np.zeros((len(w.world), 6))
    for _ in range(g.ramp_steps):
        g.step(zeros, zeros, zeros, zeros, np.zeros((len(w.world), 12)))
    assert not g._ramp.any()
