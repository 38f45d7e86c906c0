"""Real packet loss (`run --loss P`): every UAV and the leader in its own network namespace.

The radio hosts drop P % of the UDP packets from each other (nftables `numgen random`);
reliable QoS resends them. Lockstep must fly exactly the in-process run whatever the
loss (it only takes longer); realtime must finish with a complete bag. The rule's own
counters say how many packets were really dropped. Needs root, `ip` and `nft` (CI runs
as root and `make setup` installs nftables); elsewhere these tests skip and say why.
"""

from __future__ import annotations

import json
import math
import subprocess

import pytest

from conftest import LINE3, run_cli, run_cli_process
from uav_msgs_py.topics import bag_topics, expected_messages
from uav_sim.analysis.metrics import METRIC_KEYS
from uav_sim.app.inproc import run_inproc
from uav_sim.config.scenario import ConfigError, load_scenario


def _loss_unavailable() -> str | None:
    from uav_sim.ros.transport.netns import check_support

    try:
        check_support()
    except ConfigError as exc:
        return str(exc)
    return None


needs_loss = pytest.mark.skipif(bool(_loss_unavailable()), reason=f"lossy links: {_loss_unavailable()}")


def _namespaces() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def _run_lossy(bag, mode: str, loss: int) -> dict:
    """One run under `--loss`; checks what every lossy run must leave (or not leave) behind."""
    before = _namespaces()
    r = run_cli_process(["run", "--config", LINE3, "--mode", mode, "--bag", bag, "--loss", loss, "--json"], timeout=400)
    r.ok()
    assert "UDP transport and subnet discovery forced" in r.err
    assert _namespaces() == before, "the run left network namespaces behind"
    record = r.record
    run_info = json.loads((bag.with_name("bag.run") / "run.json").read_text())
    assert len(set(run_info["namespaces"].values())) == len(run_info["pids"])  # one namespace per process
    return record


@pytest.mark.slow
@pytest.mark.root
@needs_loss
def test_lockstep_under_20_percent_loss_flies_exactly_the_in_process_run(no_strays):
    from rosbags.highlevel import AnyReader

    record = _run_lossy(no_strays, "lockstep", 20)
    assert 15.0 <= record["radio_dropped_pct"] <= 25.0, record["radio_dropped_pct"]  # measured by nftables
    assert record["radio_packets"] > 1000
    single = run_inproc(str(LINE3), "ref_pd", [], None)
    for key in METRIC_KEYS:
        assert record[key] == single[key], key  # reliable QoS resent every lost sample
    s = load_scenario(LINE3)
    with AnyReader([no_strays]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {t: expected_messages(t, s.steps, s.n) for t in bag_topics(s.n, lockstep=True)}


@pytest.mark.slow
@pytest.mark.root
@needs_loss
def test_realtime_under_20_percent_loss_completes_with_a_whole_bag(no_strays):
    record = _run_lossy(no_strays, "realtime", 20)
    assert 15.0 <= record["radio_dropped_pct"] <= 25.0, record["radio_dropped_pct"]
    assert record["recorded_pct"] == 100.0  # the ground links (recorder, clock) are not lossy
    assert math.isfinite(record["final_task_error_m"]) and math.isfinite(record["J_total"])


@pytest.mark.parametrize("loss, message", [("101", "a percentage 0..100"), ("-1", "a percentage 0..100")])
def test_bad_loss_values_exit_2(loss, message, capsys, tmp_path):
    code, _, err = run_cli(["run", "--config", LINE3, "--mode", "lockstep", "--bag", tmp_path / "bag", "--loss", loss],
                           capsys)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_loss_without_root_is_refused_in_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr("os.geteuid", lambda: 1000)
    code, _, err = run_cli(["run", "--config", LINE3, "--mode", "lockstep", "--bag", tmp_path / "b", "--loss", "10"],
                           capsys)
    assert code == 2
    assert "run as root" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "b").exists() and not (tmp_path / "b.run").exists()  # refused before anything
