"""The safety filter: barrier certificates on the heard UAVs' states (uav_consensus.safety).

Pure-function properties over generated configurations, then the closed loop in the engine:
formations whose UAVs start in each other's places collide without the filter and keep the
floor with it, and the fault-free paper run is unchanged to the last bit.
"""

from __future__ import annotations

import copy

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from conftest import LINE3, PAPER, run_cli
from uav_consensus.safety import ESCAPE, FILTERED, NO_BOX, PASS, RELAXED, barrier_rows, line_authority, safe_accel
from uav_sim.analysis.metrics import score_trajectory
from uav_sim.config.scenario import ConfigError, load_raw, load_scenario, parse_scenario, scenario_to_dict
from uav_sim.config.variants import load_variant
from uav_sim.core.wiring import uav_group, uav_wiring
from uav_sim.engine.delayed import run_delayed
from uav_sim.engine.inproc import run

RADIUS, GAMMA, A_USE = 0.35, 100.0, 0.39
BOX = np.array([0.39, 0.39, 3.5])


def _case(rng: np.random.Generator) -> tuple:
    m = int(rng.integers(1, 6))
    p_i = rng.normal(0, 1, 3)
    P = p_i + rng.normal(0, 0.6, (m, 3))
    V = rng.normal(0, 0.5, (m, 3))
    return rng.normal(0, 1.0, 3), p_i, rng.normal(0, 0.5, 3), P, V, rng.uniform(0, 0.1, m)


def _rows(case: tuple) -> tuple[np.ndarray, np.ndarray, int]:
    _, p_i, v_i, P, V, infl = case
    G, h, esc = np.zeros((P.shape[0], 3)), np.zeros(P.shape[0]), np.zeros(3)
    inside = barrier_rows(p_i, v_i, P, V, infl, RADIUS, GAMMA, BOX, G, h, esc)
    return G, h, inside


def _osqp(a_nom: np.ndarray, G: np.ndarray, h: np.ndarray, box: np.ndarray | None) -> np.ndarray:
    A = np.vstack([G, np.eye(3)]) if box is not None else G
    lo = np.concatenate([np.full(len(G), -np.inf), -box]) if box is not None else np.full(len(G), -np.inf)
    hi = np.concatenate([h, box]) if box is not None else h
    solver = osqp.OSQP()
    solver.setup(sp.csc_matrix(np.eye(3)), -a_nom, sp.csc_matrix(A), lo, hi, verbose=False,
                 eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polish=True)
    return solver.solve().x


def test_generated_configurations_are_filtered_exactly_and_deterministically():
    rng = np.random.default_rng(20240717)
    seen = set()
    for _ in range(600):
        case = _case(rng)
        a_nom = case[0]
        out = np.empty(3)
        how = safe_accel(*case, RADIUS, GAMMA, A_USE, BOX, out)
        again = np.empty(3)
        assert safe_accel(*copy.deepcopy(case), RADIUS, GAMMA, A_USE, BOX, again) == how
        assert again.tobytes() == out.tobytes()  # same inputs, same bits
        seen.add(how)
        G, h, inside = _rows(case)
        if how == PASS:
            assert out.tobytes() == a_nom.tobytes() and np.all(G @ a_nom <= h + 1e-9 * (1 + abs(h)))
        elif how in (FILTERED, NO_BOX):
            assert np.all(G @ out <= h + 1e-7 * (1 + abs(h))), (G @ out - h)
            box = BOX if how == FILTERED else None
            if box is not None:
                assert np.all(np.abs(out) <= BOX + 1e-9)
            ref = _osqp(a_nom, G, h, box)
            # the exact active set is at least as near as OSQP's answer, and agrees with it
            assert np.linalg.norm(out - a_nom) <= np.linalg.norm(ref - a_nom) + 1e-6
            np.testing.assert_allclose(out, ref, atol=1e-4)
        elif how == ESCAPE:
            assert inside > 0 and np.linalg.norm(out) == pytest.approx(A_USE)
        else:
            assert how == RELAXED
    assert {PASS, FILTERED, ESCAPE} <= seen


def _barrier(p: np.ndarray, v: np.ndarray, pj: np.ndarray, vj: np.ndarray, infl: float) -> float:
    dp, dv = p - pj, v - vj
    d = np.linalg.norm(dp)
    return np.sqrt(4 * line_authority(dp / d, BOX) * (d - RADIUS - infl)) + dp @ dv / d


def test_the_barrier_rows_are_the_time_derivative_of_h_along_any_motion():
    """h_row = (gamma h^3 d + d h' - dp.(a_i - a_j)) / 2 for any accelerations: checked against a
    central difference of h along the motion, turning lines included (the a' term)."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        p_i, pj = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
        if np.linalg.norm(p_i - pj) < RADIUS + 0.2:
            continue
        v_i, vj, a_i, a_j = (rng.normal(0, 0.5, 3) for _ in range(4))
        infl = 0.05
        G, h, esc = np.zeros((1, 3)), np.zeros(1), np.zeros(3)
        barrier_rows(p_i, v_i, pj[None], vj[None], np.array([infl]), RADIUS, GAMMA, BOX, G, h, esc)
        eps = 1e-5

        def at(t: float, p_i=p_i, v_i=v_i, a_i=a_i, pj=pj, vj=vj, a_j=a_j) -> float:
            return _barrier(p_i + v_i * t + a_i * t * t / 2, v_i + a_i * t, pj + vj * t + a_j * t * t / 2,
                            vj + a_j * t, 0.05)
        dp = p_i - pj
        d = np.linalg.norm(dp)
        hdot = (at(eps) - at(-eps)) / (2 * eps)
        expect = 0.5 * (GAMMA * at(0.0) ** 3 * d + d * hdot - dp @ (a_i - a_j))
        assert h[0] == pytest.approx(expect, rel=1e-5, abs=1e-6)


def test_a_vertical_pair_brakes_with_the_vertical_limit_and_a_horizontal_one_with_the_horizontal():
    assert line_authority(np.array([0.0, 0.0, 1.0]), BOX) == pytest.approx(BOX[2])
    assert line_authority(np.array([1.0, 0.0, 0.0]), BOX) == pytest.approx(BOX[0])
    for n in np.random.default_rng(3).normal(0, 1, (200, 3)):
        n /= np.linalg.norm(n)
        a = line_authority(n, BOX)
        assert BOX.min() - 1e-12 <= a and np.all(np.abs(a * n) <= BOX + 1e-12)  # in the box, never below the old


def test_far_apart_uavs_pass_the_nominal_command_unchanged():
    a_nom = np.array([0.3, -0.2, 1.5])
    out = np.empty(3)
    P, V = np.array([[0.0, 0.78, 0.0], [0.0, -0.78, 0.0]]), np.zeros((2, 3))
    assert safe_accel(a_nom, np.zeros(3), np.zeros(3), P, V, np.full(2, 0.05), 0.3, GAMMA, A_USE, BOX, out) == PASS
    assert out.tobytes() == a_nom.tobytes()


def _crossing_raw(formation: np.ndarray, duration: float = 8.0, hear: str = "all") -> dict:
    """A chain graph, every UAV filtering against every other (hear all); with hear neighbours the
    graph is complete, so that every pair that may meet is heard through the default wiring."""
    n = len(formation)
    edges = ([[i, i + 1] for i in range(1, n)] if hear == "all" else
             [[i, j] for i in range(1, n + 1) for j in range(i + 1, n + 1)])
    raw = load_raw(LINE3)
    raw.update(name="crossing", duration=duration, formation=formation.tolist(),
               graph={"edges": edges, "leader": [1]}, reference={"start": [0, 0, 1, 0, 0, 0], "accel": []},
               safety={"enabled": True, "hear": hear})
    return raw


def crossing_cases(seed: int, count: int, hear: str = "all") -> list[tuple[dict, np.ndarray]]:
    """Formations (raw scenarios) and start positions in which UAVs must pass through each other:
    a random formation with one pair of UAVs swapped, and four corners swapped diagonally."""
    rng = np.random.default_rng(seed)
    out = []
    square = np.array([[1.0, 1.0, 0], [-1.0, 1.0, 0], [-1.0, -1.0, 0], [1.0, -1.0, 0]])
    out.append((_crossing_raw(square, hear=hear), square[[2, 3, 0, 1]] + [0, 0, 1]))
    while len(out) < count:
        n = int(rng.integers(2, 5))
        form = rng.uniform(-1.5, 1.5, (n, 3)) * [1, 1, 0]  # level: the swapped pair meets head-on
        gaps = [np.linalg.norm(form[i] - form[j]) for i in range(n) for j in range(i + 1, n)]
        if min(gaps) < 0.8:
            continue
        i, j = rng.choice(n, 2, replace=False)
        perm = np.arange(n)
        perm[[i, j]] = perm[[j, i]]
        out.append((_crossing_raw(form, hear=hear), form[perm] + [0, 0, 1]))
    return out


def _min_separation(pos: np.ndarray) -> float:
    n = pos.shape[1]
    return min(float(np.linalg.norm(pos[:, i] - pos[:, j], axis=1).min()) for i in range(n) for j in range(i + 1, n))


@pytest.mark.slow
@pytest.mark.parametrize("hear", ["all", "neighbours"])
def test_uavs_that_collide_without_the_filter_keep_the_floor_with_it(hear):
    collided = 0
    for raw, start in crossing_cases(7, 6, hear):
        off = copy.deepcopy(raw)
        off["safety"] = {"enabled": False}
        bare = _min_separation(run(parse_scenario(off, "crossing"), start_positions=start).pos)
        traj = run(parse_scenario(raw, "crossing"), start_positions=start)
        if bare < 0.2:
            collided += 1
        assert _min_separation(traj.pos) >= 0.2, (raw["formation"], bare)
        assert traj.safety_active_steps > 0 or bare >= 0.2
    assert collided >= 3  # the cases do collide without it: the test can fail


@pytest.mark.slow
def test_the_floor_holds_with_every_link_50_ms_late():
    """The delayed engine: every UAV steps over its own LocalWorld, its neighbours' states five
    steps old (inflated by |v| x 50 ms)."""
    for raw, start in crossing_cases(7, 4):
        off = copy.deepcopy(raw)
        off["safety"] = {"enabled": False}
        bare = _min_separation(run_delayed(parse_scenario(off, "crossing"), 5, start_positions=start)["pos"])
        held = _min_separation(run_delayed(parse_scenario(raw, "crossing"), 5, start_positions=start)["pos"])
        assert held >= 0.2, (raw["formation"], bare, held)


@pytest.mark.slow
@pytest.mark.parametrize(("variant", "j_total"), [
    ("ref_pd", 2.344407856058581), ("proposed", 1.9129223716427983), ("no_ref", 11.034143546222587),
    ("traditional", 1.8769470719653407), ("leader_follower", 27.857455694181095)])  # LF: the followers read
    # the leader UAV's state as decoded from its Odometry (odometry_frames.as_heard), as the nodes do
def test_the_fault_free_paper_run_is_unchanged_with_the_filter_on(variant, j_total):
    s, _ = load_variant(PAPER, variant, ["safety.enabled=true"])
    assert s.safety.enabled
    traj = run(s, variant)
    assert traj.safety_active_steps == 0
    assert score_trajectory(traj)["J_total"] == j_total  # bit for bit
    off, _ = load_variant(PAPER, variant, ["safety.enabled=false"])
    np.testing.assert_array_equal(run(off, variant).state, traj.state)


def test_the_safety_key_parses_round_trips_and_refuses_bad_values():
    raw = _crossing_raw(np.array([[0, 0.8, 0], [0, 0, 0]]))
    raw["safety"] = {"enabled": True, "hear": "neighbours", "radius_m": 0.4, "gamma": 5, "accel_share": 0.5}
    s = parse_scenario(raw, "t")
    assert (s.safety.enabled, s.safety.hear, s.safety.radius_m, s.safety.gamma) == (True, "neighbours", 0.4, 5.0)
    back = parse_scenario(scenario_to_dict(s), "t")
    assert back.safety == s.safety and scenario_to_dict(back) == scenario_to_dict(s)
    for bad, word in [({"hear": "some"}, "hear"), ({"radius_m": -1}, "radius_m"), ({"accel_share": 2}, "accel_share"),
                      ({"colour": 1}, "colour")]:
        raw["safety"] = bad
        with pytest.raises(ConfigError, match=word):
            parse_scenario(raw, "t")


def test_the_ablation_switch_and_a_bad_value_on_the_command_line(capsys):
    on = run_cli(["run", "--config", LINE3, "--variant", "ref_pd", "--json", "--set", "safety.enabled=true",
                  "--set", "safety.radius_m=0.74"], capsys).ok().record
    off = run_cli(["run", "--config", LINE3, "--variant", "ref_pd", "--json", "--set", "safety.enabled=true",
                   "--set", "safety.radius_m=0.74", "--set", "safety.enabled=false"], capsys).ok().record
    assert on["J_total"] != off["J_total"]  # the filter acts at Ds 0.79 m on the 0.8 m line; off, it does not
    code, _, err = run_cli(["run", "--config", LINE3, "--set", "safety.hear=some"], capsys)
    assert code == 2 and "safety.hear" in err and len(err.strip().splitlines()) == 1


def test_a_dropped_uav_leaves_the_filter_and_comes_back():
    s = load_scenario(LINE3, ["safety.enabled=true", "safety.radius_m=0.74"])
    w = uav_wiring(s, 1)
    group = uav_group(s, w)
    veh = np.zeros((len(w.world), 12))
    veh[:, :3] = [[0, 0, 0], [0, 0.8, 0], [0, -0.8, 0], [0, 0, 0]][: len(w.world)]
    veh[w.row_of(0), 4] = -0.5  # uav_1 closes in on uav_2
    r_d, zero = np.zeros((1, 3)), np.zeros((1, 3))
    filt = group.safety
    assert filt.corrections(veh[:1], r_d, zero, zero, group.p, veh, None) is not None
    group.drop({w.row_of(0), w.row_of(2)})  # silent: obstacles at rest where they were last heard
    own = veh[:1].copy()
    own[0, 4] = 0.5  # uav_2 now closes in on where uav_1 was last heard (uav_1's own velocity is ignored)
    assert filt.corrections(veh[:1], r_d, zero, zero, group.p, veh, None) is None
    ghost = filt.corrections(own, r_d, zero, zero, group.p, veh, None)
    assert ghost is not None and ghost[0, 1] < 0.0  # held back from the ghost
    for _ in range(filt.ghost_steps - 2):  # still there until ghost_s has passed ...
        assert filt.corrections(own, r_d, zero, zero, group.p, veh, None) is not None
    assert filt.corrections(own, r_d, zero, zero, group.p, veh, None) is None  # ... then forgotten
    group.restore({w.row_of(0)})
    assert filt.corrections(veh[:1], r_d, zero, zero, group.p, veh, None) is not None


def test_a_silent_uav_is_a_ghost_only_for_ghost_s():
    """ghost_s 0: a dropped UAV leaves the filter at once; the default keeps it 2 s (200 steps)."""
    s = load_scenario(LINE3, ["safety.enabled=true", "safety.radius_m=0.74", "safety.ghost_s=0"])
    w = uav_wiring(s, 1)
    group = uav_group(s, w)
    assert group.safety.ghost_steps == 0
    group.drop({w.row_of(0)})
    assert (group.safety.heard[[q for q, j in enumerate(group.safety.csr.idx) if j == w.row_of(0)]] == 0).all()
    assert uav_group(load_scenario(LINE3, ["safety.enabled=true"]), w).safety.ghost_steps == 200


def test_per_uav_stepping_equals_the_engine_while_the_filter_acts():
    """One group per UAV over its LocalWorld (as the nodes and the delayed engine step) gives the
    whole-formation engine's bits with the filter correcting commands."""
    s = load_scenario(LINE3, ["safety.enabled=true", "safety.radius_m=0.74"])
    engine = run(s)
    assert engine.safety_active_steps > 0
    np.testing.assert_array_equal(run_delayed(s, 0)["pos"], engine.pos)


def test_a_uav_held_behind_another_steps_aside_on_its_right():
    """Face to face, the barrier alone only brakes (a deadlock); the blocked UAV's command gets a
    push across the line, to opposite sides for the two ends of a pair."""
    s = load_scenario(LINE3, ["safety.enabled=true", "safety.radius_m=0.3"])
    w = uav_wiring(s, 1)
    group = uav_group(s, w)
    filt, others = group.safety, [q for q in range(len(w.world)) if q != w.row_of(0)]
    sides = []
    for sign in (1.0, -1.0):  # uav_2 at the origin, uav_1 0.6 m along +-y, uav_3 far away
        veh = np.zeros((len(w.world), 12))
        veh[w.row_of(0), 1] = 0.6 * sign
        for q in others[1:]:
            veh[q, :3] = [50.0, 50.0, 0.0]
        veh[0, 4] = 0.8 * sign  # closing at 0.8 m/s, its set-point beyond uav_1
        r_d = np.array([[0.0, 3.0 * sign, 0.0]])
        da = filt.corrections(veh[:1], r_d, np.zeros((1, 3)), np.zeros((1, 3)), group.p, veh, None)
        assert da is not None and da[0, 1] * sign < 0.0  # braked along the line ...
        sides.append(da[0, 0])
    assert sides[0] * sides[1] < 0.0 and min(abs(x) for x in sides) > 1e-3  # ... and pushed to opposite sides
