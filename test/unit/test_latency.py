"""Latency pairing: a message is (topic, step); receive - publish, from the nodes' logs."""
import json

import numpy as np
import pytest

from uav_sim.analysis.latency import MISSING, StepLog, decode, missed_periods, pair


def test_step_log_keeps_the_first_event_of_a_step_and_ignores_steps_out_of_range():
    log = StepLog(steps=3)
    log.mark("/a", 1, 250)
    log.mark("/a", 1, 900)  # a second message of step 1: the first one counts
    log.mark("/a", 7, 5)  # beyond the mission
    log.mark("/a", -1, 5)
    assert decode(log.encode()["/a"]).tolist() == [MISSING, 250, MISSING, MISSING]


def test_pair_subtracts_the_publishers_log_from_the_receivers_and_survives_json():
    tx, rx_b, rx_c = StepLog(4), StepLog(4), StepLog(4)
    for k, us in enumerate([100, 120, 90, 110, 130]):
        tx.mark("/uav_1/state", k, us)
    for k, us in [(0, 400), (1, 320), (3, 1110), (4, 140)]:  # step 2 never arrived at b
        rx_b.mark("/uav_1/state", k, us)
    rx_c.mark("/uav_9/state", 0, 500)  # its publisher left no log: nothing to pair
    reports = [{"node": "uav_1", "published_us": tx.encode(), "received_us": {}},
               {"node": "uav_2", "published_us": {}, "received_us": rx_b.encode()},
               {"node": "uav_3", "received_us": rx_c.encode()}]
    reports = json.loads(json.dumps(reports))
    pooled = pair(reports)
    want = np.array([300, 200, 1000, 10]) / 1e3
    assert pooled == reports[1]["latency_ms"]  # one receiver: the mission's figures are its own
    lat = reports[1]["latency_ms"]
    assert lat["n"] == 4 and lat["min"] == pytest.approx(0.01) and lat["max"] == pytest.approx(1.0)
    assert lat["p50"] == pytest.approx(np.percentile(want, 50)) and lat["p99"] == pytest.approx(np.percentile(want, 99))
    assert "latency_ms" not in reports[0] and "latency_ms" not in reports[2]
    assert not any(k in r for r in reports for k in ("published_us", "received_us"))  # the logs are consumed


def test_pooled_latency_covers_every_receiver_and_lockstep_has_none():
    tx, rx_a, rx_b = StepLog(1), StepLog(1), StepLog(1)
    tx.mark("/t", 0, 0)
    tx.mark("/t", 1, 0)
    rx_a.mark("/t", 0, 1000)
    rx_b.mark("/t", 0, 3000)
    rx_b.mark("/t", 1, 5000)
    reports = [{"published_us": tx.encode()}, {"received_us": rx_a.encode()}, {"received_us": rx_b.encode()}]
    pooled = pair(reports)
    assert pooled["n"] == 3 and pooled["p50"] == 3.0 and (pooled["min"], pooled["max"]) == (1.0, 5.0)
    assert pair([{"node": "uav_1"}, {"node": "clock"}]) is None


def test_missed_periods_count_the_mission_nodes_only():
    reports = [{"role": "uav", "missed_periods": 3}, {"role": "leader", "missed_periods": 1},
               {"role": "uav"}, {"role": "recorder", "missed_periods": 99}]
    assert missed_periods(reports, 100) == (4, 300)
