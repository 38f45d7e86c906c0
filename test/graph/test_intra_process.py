"""Intra-process delivery (uav_sim.ros.transport.intra_process) with real rclpy and Fast DDS.

The probe runs in a process of its own, on a domain of its own with localhost discovery,
and is killed whatever happens.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import domain_env

PROBE = Path(__file__).with_name("intra_process_probe.py")
pytestmark = pytest.mark.slow  # the probe starts rclpy and Fast DDS in a process of its own, twice


@pytest.fixture(scope="module", params=["events", "single"])
def probe(request) -> dict:
    from domain_coordinator import domain_id  # module-scoped: the function-scoped ros_domain fixture cannot serve

    with domain_id() as domain:
        proc = subprocess.Popen([sys.executable, str(PROBE), request.param], env=domain_env(domain),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            out, err = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out.strip().splitlines()[-1])


def test_same_process_readers_get_every_message_once_in_order_and_nothing_goes_to_dds(probe):
    assert probe["matched"]  # the DDS subscription exists: the graph is unchanged
    local = probe["local"]
    assert local["got"] == list(range(100))
    assert local["u"] == list(range(100))  # what the callback published on, handed on too
    assert local["written"] == 0
    assert local["nested"] == 0  # no callback ran inside another


def test_hold_queues_until_its_block_ends(probe):
    assert probe["held_inside"] == 100
    assert probe["held_after"] == 101


def test_with_a_reader_in_another_participant_every_reader_hears_each_message_once_over_dds(probe):
    assert probe["remote_matched"]
    r = probe["remote"]
    assert r["remote"] == list(range(200, 300))
    assert r["got"] == list(range(200, 300))
    assert r["written"] == 100
    assert r["handed_over"] == 100  # only the 100 the callback published on /u, read in this process alone


def test_a_publisher_in_another_participant_is_heard(probe):
    assert probe["foreign"] == list(range(1000, 1010))


def test_a_long_chain_returns_to_the_executor_and_completes(probe):
    assert probe["remote_gone"]
    chain = probe["chain"]
    assert chain["got"] == list(range(5000, 5500))
    assert chain["resumes"] > 0  # zero budget: back to the executor every 32 hand-overs
    assert chain["nested"] == 0
