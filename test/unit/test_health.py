"""Health monitoring: each check on synthetic arrays, the engine on the paper scenario and
on a diverging one, the CLI's warning line and exit codes, scenario bounds."""

from __future__ import annotations

import functools
import inspect
import json

import numpy as np
import pytest

from conftest import CONFIG, PAPER, ROOT, run_cli, run_cli_process
from uav_reference_ctrl.qp import STATUS_FAILED, STATUS_RELAXED, STATUS_SLOWED, STATUS_SOLVED, STATUS_UNCERTIFIED
from uav_sim.config.scenario import ConfigError, load_scenario, parse_scenario, scenario_to_dict
from uav_sim.config.variants import VARIANTS, load_variant
from uav_sim.core import health as H

DIVERGING = ROOT / "test" / "data" / "diverging_grid9.yaml"
DT = 0.01
LIMITS = H.HealthLimits(max_error_m=5.0, max_spread_m=5.0)


def _accepts_allow_unstable(f) -> bool:
    return "allow_unstable" in inspect.signature(f).parameters


def unstable_ok(f) -> dict:
    """allow_unstable=True for loaders that have it (a load-time stability check refuses the
    diverging scenario without it), nothing for those that do not."""
    return {"allow_unstable": True} if _accepts_allow_unstable(f) else {}


@functools.cache
def cli_unstable_flag() -> tuple[str, ...]:
    """--allow-unstable when `uav-formation run --help` lists it."""
    out = run_cli_process(["run", "--help"]).out
    return ("--allow-unstable",) if "--allow-unstable" in out else ()


def steady(k1: int = 201, n: int = 3) -> dict:
    """A calm run: UAVs on their desired positions, estimates agreeing, governor inactive."""
    rng = np.random.default_rng(0)
    state = np.zeros((k1, n, 12))
    state[:, :, :3] = rng.normal(size=(n, 3))
    r_d = state[:, :, :3] + 0.01
    xi = np.zeros((k1, n, 6))
    xi[:, :, 0] = np.linspace(0, 1, k1)[:, None]
    ref = (xi[:, 0].copy(), np.zeros((k1, 6)), np.zeros((k1, 6)))
    return {"state": state, "r_d": r_d, "xi": xi, "ref": ref, "qp": np.full(k1, STATUS_SOLVED)}


def offline(run: dict, spread_of=None) -> H.Health:
    m = H.HealthMonitor(LIMITS, DT, 1.0)
    ks = np.arange(run["state"].shape[0])
    m.finite(ks, "state", run["state"], 2)
    m.finite(ks, "desired position", run["r_d"], 2)
    m.finite(ks, "estimate", run["xi"], 2)
    m.error(ks, run["state"], run["r_d"])
    m.spread(ks, run["xi"] if spread_of is None else run["xi"][:, spread_of])
    for a in run["ref"]:
        m.finite(ks, "reference", a, 1)
    m.governor(ks, run["qp"])
    return m.health


def stepwise(run: dict) -> H.Health:
    """The same run fed one step at a time, as a node does."""
    m = H.HealthMonitor(LIMITS, DT, 1.0)
    for k in range(run["state"].shape[0]):
        m.uav_step(k, run["state"][k], run["r_d"][k], run["xi"][k], run["xi"][k])
        m.leader_step(k, [a[k] for a in run["ref"]], int(run["qp"][k]))
    return m.health


def test_a_calm_run_is_healthy():
    run = steady()
    assert offline(run) == stepwise(run) == H.Health(True, ())


def test_a_growing_formation_error_is_reported_from_when_it_passes_the_bound():
    run = steady()
    k = np.arange(201)
    run["state"][:, 1, 0] += np.where(k >= 50, 1e-3 * np.exp(0.1 * (k - 50)), 0.0)  # exp(15) mm at the end
    h = offline(run)
    first = int(np.flatnonzero(np.linalg.norm(run["state"][:, :, :3] - run["r_d"], axis=2).max(axis=1) > 5.0)[0])
    assert not h.healthy and len(h.reasons) == 1
    assert h.reasons[0].startswith("formation error 3.3e+03 m > 5 m from t = ")
    assert h.reasons[0].endswith(f"t = {round(first * DT, 2):g} s")
    assert stepwise(run) == h  # the incremental form says the same


def test_estimates_drifting_apart_in_angle_count_by_the_formation_radius():
    run = steady()
    run["xi"][100:, 2, 3] = 2.0  # one UAV's roll estimate 2 rad off: 2 m at radius 1 m
    assert offline(run).healthy  # 2 m < 5 m
    run["xi"][150:, 2, 3] = 6.0  # 6 m
    h = offline(run)
    assert h.reasons == ("frame estimates 6 m apart > 5 m from t = 1.5 s",)
    assert stepwise(run) == h
    # a UAV left out of the comparison (cut off from the leader by a lost neighbour) does not count
    assert offline(run, spread_of=[0, 1]).healthy


@pytest.mark.parametrize("where, kind", [("state", "state"), ("r_d", "desired position"), ("xi", "estimate"),
                                         ("ref", "reference")])
def test_each_non_finite_value_is_reported(where, kind):
    run = steady()
    target = run["ref"][1] if where == "ref" else run[where]
    target[120, ..., 0] = np.nan
    target[150, ..., 0] = np.inf
    h = offline(run)
    assert not h.healthy
    assert f"non-finite {kind} at t = 1.2 s" in h.reasons
    assert stepwise(run).reasons == h.reasons


def test_failed_governor_steps_are_counted():
    run = steady()
    run["qp"][[10, 11, 40]] = [STATUS_RELAXED, STATUS_FAILED, STATUS_UNCERTIFIED]
    run["qp"][60:80] = STATUS_SLOWED  # scaled back towards a certified stop: working as meant
    h = offline(run)
    assert h.reasons == ("governor failed on 3 steps from t = 0.1 s",)
    assert stepwise(run) == h


def test_a_rejoined_uav_is_checked_once_it_has_caught_up():
    m = H.HealthMonitor(LIMITS, DT, 1.0)
    m.catching_up()  # a respawned UAV starts where it was last seen
    r_d = np.zeros((1, 3))
    for k, err in enumerate([9.0, 7.0, 4.0, 3.0, 6.0]):
        m.error(k, np.array([[err, 0.0, 0.0]]), r_d)
    assert m.health.reasons == ("formation error 6 m > 5 m from t = 0.04 s",)  # only once it had caught up
    offline = H.HealthMonitor(LIMITS, DT, 1.0)
    offline.catching_up()
    errors = np.array([9.0, 7.0, 4.0, 3.0, 6.0])
    offline.error(np.arange(5), np.stack([errors, 0 * errors, 0 * errors], axis=1)[:, None], np.zeros((5, 1, 3)))
    assert offline.health == m.health


def test_the_checks_take_any_leading_axes():
    xi = np.random.default_rng(1).normal(size=(4, 5, 6))
    pairs = [np.linalg.norm(x[i, :3] - x[j, :3]) + 2.0 * np.linalg.norm(x[i, 3:] - x[j, 3:])
             for x in xi for i in range(5) for j in range(i + 1, 5)]
    np.testing.assert_allclose(H.estimate_spread(xi, 2.0), np.reshape(pairs, (4, 10)).max(axis=1))
    assert H.estimate_spread(xi[0], 2.0) == pytest.approx(max(pairs[:10]))
    assert H.estimate_spread(xi[:, :1], 2.0).tolist() == [0.0] * 4  # nobody to disagree with
    pos, r_d = xi[..., :3], xi[..., 3:]
    np.testing.assert_allclose(H.formation_error(pos, r_d), np.linalg.norm(pos - r_d, axis=2).max(axis=1))


def test_connected_to_leader_leaves_out_uavs_cut_off_by_a_loss():
    s = load_scenario(PAPER)  # edges 1-2, 1-3, 1-6, 6-4, 4-5; leader at 1
    keep = [0, 1, 2, 4, 5]  # uav_4 lost: uav_5 hangs on it alone
    assert H.connected_to_leader(s.graph.adjacency, s.graph.leader_links, keep) == [0, 1, 2, 5]
    assert H.connected_to_leader(s.graph.adjacency, s.graph.leader_links, range(6)) == list(range(6))


def test_merge_keeps_the_record_and_names_the_nodes():
    ok, bad = H.Health(), H.Health(False, ("formation error 30 m > 20 m from t = 4 s",))
    node = H.Health(False, ("frame estimates 40 m apart > 20 m from t = 3.9 s",))
    assert H.merge(ok, {"uav_1": ok, "virtual_leader": ok}) == ok
    both = H.merge(bad, {"uav_1": node, "uav_2": ok})
    assert both.reasons == (*bad.reasons, "unhealthy by their own checks too: uav_1")
    only_nodes = H.merge(ok, {"uav_1": node, "uav_2": node, "uav_3": node, "uav_4": node})
    assert not only_nodes.healthy and len(only_nodes.reasons) == 4 and only_nodes.reasons[-1] == "1 more from the nodes"
    assert H.record_fields(bad) == {"healthy": False, "health": bad.reasons[0]}
    assert H.Health.from_dict(node.to_dict()) == node


def test_default_bounds_come_from_the_formation_and_a_scenario_may_set_them(paper_yaml):
    s = load_scenario(PAPER)
    assert H.formation_diameter(s.formation) == pytest.approx(4.0)
    assert H.limits_for(s) == H.HealthLimits(20.0, 20.0)  # max(20 m, 5 x 4 m)
    grid = load_scenario(DIVERGING, **unstable_ok(load_scenario))
    assert H.limits_for(grid).max_error_m == pytest.approx(H.DEFAULT_FLOOR_M)  # 5 x 2.83 m is less
    tight = parse_scenario({**paper_yaml, "health": {"max_error_m": 0.5}}, "x", CONFIG)
    assert H.limits_for(tight) == H.HealthLimits(0.5, 20.0)
    assert parse_scenario(scenario_to_dict(tight), "x").health == tight.health  # nodes and bags carry it
    for bad, message in (({"max_error_m": 0}, "must be > 0"), ({"max_spread_m": "far"}, "expected a number"),
                         ({"max_eror_m": 1}, "unknown key"), (3, "expected a mapping")):
        with pytest.raises(ConfigError, match=message):
            parse_scenario({**paper_yaml, "health": bad}, "x", CONFIG)


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
def test_the_engine_finds_the_paper_scenario_healthy(variant):
    from uav_sim.engine.inproc import run

    s, _ = load_variant(PAPER, variant)
    traj = run(s, variant)
    assert traj.health == H.Health(True, ()), traj.health


def test_the_engine_finds_a_diverging_scenario_unhealthy():
    from uav_sim.engine.inproc import run

    s, _ = load_variant(DIVERGING, "ref_pd", **unstable_ok(load_variant))
    traj = run(s, "ref_pd")
    h = traj.health
    assert not h.healthy
    kinds = [r.split(" ")[0] + " " + r.split(" ")[1] for r in h.reasons]
    assert kinds[:2] == ["formation error", "frame estimates"], h.reasons
    # flying apart, two UAVs may cross paths (uav_3 and uav_7 at 0.13 m without a safety layer)
    assert all("(separation floor)" in r for r in h.reasons[2:]), h.reasons
    # the estimates run away exponentially: past the bound by far by the end
    assert H.estimate_spread(traj.xi[-1], H.formation_radius(s.formation)) > 10 * H.limits_for(s).max_spread_m


@pytest.mark.slow
def test_an_unhealthy_run_warns_once_prints_its_metrics_and_exits_1():
    r = run_cli_process(["run", "--config", DIVERGING, "--variant", "ref_pd", "--mode", "inproc", *cli_unstable_flag()])
    assert r.code == 1, r.err
    lines = r.err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("uav-formation: warning: unhealthy run (ref_pd): formation error ")
    table = dict(line.split(None, 1) for line in r.out.strip().splitlines() if len(line.split(None, 1)) == 2)
    assert table["healthy"] == "no" and float(table["J_total"]) > 0 and "max_error_m" in table
    assert table["health"] == lines[0].split("): ", 1)[1]  # the same reasons


@pytest.mark.slow
def test_a_healthy_run_exits_0_without_a_warning():
    r = run_cli_process(["run", "--config", PAPER, "--variant", "ref_pd", "--mode", "inproc", "--json"])
    assert r.code == 0, r.err
    assert "warning" not in r.err
    record = json.loads(r.out)
    assert record["healthy"] is True and record["health"] == ""


@pytest.mark.slow
def test_compare_warns_for_each_unhealthy_variant(capsys):
    code, out, err = run_cli(["compare", "--config", DIVERGING, "--mode", "inproc", "--quiet", *cli_unstable_flag()],
                             capsys)
    assert code == 1, err
    warned = [line.split("(")[1].split(")")[0] for line in err.strip().splitlines()]
    assert warned == ["no_ref", "ref_pd", "proposed"]  # traditional and leader_follower use other laws
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[1:-1]]
            for line in out.splitlines() if line.startswith("| ")}
    col = rows["variant"].index("healthy")
    assert [rows[v][col] for v in VARIANTS] == ["yes", "no", "no", "no", "yes"]


@pytest.mark.slow
def test_exit_codes_are_documented():
    from uav_sim.cli import parser as cli

    text = cli.build_parser().format_help()
    for code in ("0", "1", "2", "130"):
        assert f"\n  {code} " in text and f"\n  {code} " in cli.__doc__
    run_help = run_cli_process(["run", "--help"]).out
    assert "Exit codes:" in run_help and "unhealthy" in run_help
    doc = (ROOT / "docs" / "cli.md").read_text()
    assert "## Exit codes" in doc and "| 130 |" in doc
    assert "docs/cli.md" in (ROOT / "README.md").read_text()



# --- separation: two UAVs closer than scoring.separation_floor ---------------------------

def closing(k1: int = 201, n: int = 4, closest: float = 0.05, at: int = 130) -> np.ndarray:
    """(k1, n, 12) states 1 m apart on a line, where UAVs 1 and 2 (0-based) close to `closest` m
    at step `at` and part again."""
    state = np.zeros((k1, n, 12))
    state[:, :, 0] = np.arange(n)
    gap = 1.0 - (1.0 - closest) * np.clip(1.0 - np.abs(np.arange(k1) - at) / 60.0, 0.0, 1.0)
    state[:, 2, 0] = 1.0 + gap
    return state


def test_uavs_closer_than_the_floor_are_named_with_the_time_and_the_distance():
    state = closing()
    m = H.HealthMonitor(LIMITS, DT, 1.0, separation_floor_m=0.2)
    m.separation(np.arange(201), state)
    h = m.health
    assert not h.healthy
    assert h.reasons == ("uav_2 and uav_3 0.05 m apart < 0.2 m (separation floor) at t = 1.3 s",)
    step = H.HealthMonitor(LIMITS, DT, 1.0, separation_floor_m=0.2)
    for k in range(201):  # one step at a time, as a node does
        step.separation(k, state[k])
    assert step.health == h
    ids = H.HealthMonitor(LIMITS, DT, 1.0, separation_floor_m=0.2)
    ids.separation(np.arange(201), state, uav_ids=[0, 2, 4, 5])  # the UAVs scored: their own names
    assert ids.health.reasons == ("uav_3 and uav_5 0.05 m apart < 0.2 m (separation floor) at t = 1.3 s",)


def test_separation_at_or_above_the_floor_and_a_zero_floor_are_healthy():
    for closest, floor in ((0.21, 0.2), (0.05, 0.0)):
        m = H.HealthMonitor(LIMITS, DT, 1.0, separation_floor_m=floor)
        m.separation(np.arange(201), closing(closest=closest))
        assert m.health.healthy, (closest, floor)
    at_floor = np.zeros((2, 12))
    at_floor[1, 1] = 0.2  # exactly on the floor: kept it
    m = H.HealthMonitor(LIMITS, DT, 1.0, separation_floor_m=0.2)
    m.separation(0, at_floor)
    assert m.health.healthy
    m = H.HealthMonitor(LIMITS, DT, 1.0)  # no floor given: not checked
    m.separation(np.arange(201), closing())
    assert m.health.healthy
    nan = closing()
    nan[:, 1, :3] = np.nan  # a UAV with no position (the non-finite check reports it) is no pair
    m = H.HealthMonitor(LIMITS, DT, 1.0, separation_floor_m=0.2)
    m.separation(np.arange(201), nan)
    assert m.health.healthy
    np.testing.assert_allclose(H.min_separation(closing()[:, :, :3])[130], 0.05)


def paper_run(s, k1: int = 201) -> dict:
    """The paper formation flying still on its desired positions, estimates agreeing."""
    state = np.zeros((k1, s.n, 12))
    state[:, :, :3] = s.formation
    xi = np.zeros((k1, s.n, 6))
    ref = (np.zeros((k1, 6)), np.zeros((k1, 6)), np.zeros((k1, 6)))
    return {"state": state, "r_d": state[:, :, :3].copy(), "xi": xi, "ref": ref, "qp": np.full(k1, STATUS_SOLVED)}


def test_assess_and_the_bag_scorer_check_the_scenario_separation_floor(paper_yaml):
    from types import SimpleNamespace

    from uav_sim.records.bagio import bag_health

    s = load_scenario(PAPER)
    run = paper_run(s)
    h = H.assess(s, run["state"], run["r_d"], run["xi"], run["ref"], run["qp"])
    assert h.healthy, h
    mid = (s.formation[1] + s.formation[2]) / 2
    run["state"][100:, 1, :3] = mid + [0.06, 0, 0]  # uav_2 and uav_3 0.12 m apart from t = 1 s
    run["state"][100:, 2, :3] = mid - [0.06, 0, 0]
    run["r_d"] = run["state"][:, :, :3].copy()  # the formation error check stays out of it
    h = H.assess(s, run["state"], run["r_d"], run["xi"], run["ref"], run["qp"])
    assert h.reasons == ("uav_2 and uav_3 0.12 m apart < 0.2 m (separation floor) at t = 1 s",)
    bag = SimpleNamespace(scenario=s, state=run["state"], r_d=run["r_d"], xi=run["xi"], xi_c=run["ref"][0],
                          dxi_c=run["ref"][1], ddxi_c=run["ref"][2], qp_status=run["qp"])
    assert bag_health(bag) == h  # the offline scorer says the same
    assert bag_health(bag, lost={0}) == h  # named as themselves when another UAV is left out
    assert bag_health(bag, lost={1}) == h  # uav_2 scored apart (a gap) still counts while it flew
    bag.state = run["state"].copy()
    bag.state[100:, 1] = np.nan  # absent from t = 1 s: nobody too close
    assert bag_health(bag, lost={1}).healthy
    loose = parse_scenario({**paper_yaml, "scoring": {"separation_floor": 0.1}}, "x", CONFIG)
    assert H.assess(loose, run["state"], run["r_d"], run["xi"], run["ref"], run["qp"]).healthy
