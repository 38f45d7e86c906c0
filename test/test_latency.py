"""Latency pairing: a message is (topic, step); receive - publish, from the nodes' logs."""
import json

import numpy as np
import pytest

from uav_sim.latency import MISSING, StepLog, decode, pair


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
    pair(reports)
    want = np.array([300, 200, 1000, 10]) / 1e3
    lat = reports[1]["latency_ms"]
    assert lat["n"] == 4 and lat["min"] == pytest.approx(0.01) and lat["max"] == pytest.approx(1.0)
    assert lat["p50"] == pytest.approx(np.percentile(want, 50)) and lat["p99"] == pytest.approx(np.percentile(want, 99))
    assert "latency_ms" not in reports[0] and "latency_ms" not in reports[2]
    assert not any(k in r for r in reports for k in ("published_us", "received_us"))  # the logs are consumed
