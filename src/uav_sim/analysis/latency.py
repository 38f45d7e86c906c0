"""Realtime timing of a mission from its nodes' reports: neighbour-message latency for any
executor (publish call to subscriber callback) and missed periods.

rclpy's message info (DDS source and receive timestamps) is not delivered by the
EventsExecutor, so the nodes time messages themselves. In realtime mode every node logs,
per topic and step, when it called publish and when an input's callback ran, both as
microseconds after the step was due (t0 + k dt, on the one host clock). A topic has one
publisher, so a message is (topic, step), and its latency is receive - publish. The logs
travel in the nodes' reports as base64 int32 arrays and are paired here, after the run:
no process needs another's log while it runs. A multi-host run pairs what its own host's
processes sent each other (the hosts' clocks are not one). Pure numpy: no ROS.
"""
from __future__ import annotations

import base64
from typing import Any

import numpy as np

MISSING = np.iinfo(np.int32).min  # no message for this step


class StepLog:
    """Per topic, microseconds after each step was due, first event per step only.
    Plain dicts while the mission runs: 76 ns a mark, against 870 ns writing numpy scalars."""

    def __init__(self, steps: int):
        self.steps = steps
        self.us: dict[str, dict[int, int]] = {}

    def mark(self, topic: str, step: int, us_after_due: int) -> None:
        log = self.us.get(topic)
        if log is None:
            log = self.us[topic] = {}
        if step not in log and 0 <= step <= self.steps:
            log[step] = us_after_due

    def arrays(self) -> dict[str, np.ndarray]:
        """{topic: int32 array over the steps 0..steps, MISSING where nothing happened}."""
        out = {}
        for topic, log in self.us.items():
            arr = np.full(self.steps + 1, MISSING, dtype=np.int32)
            if log:
                arr[np.fromiter(log.keys(), np.int64, len(log))] = np.fromiter(log.values(), np.int64, len(log))
            out[topic] = arr
        return out

    def encode(self) -> dict[str, str]:
        """{topic: base64 of the little-endian int32 array} (compact inside a JSON report)."""
        return {t: base64.b64encode(a.astype("<i4").tobytes()).decode() for t, a in self.arrays().items()}


def decode(text: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype="<i4").astype(np.int64)


def pair(reports: list[dict[str, Any]]) -> dict[str, float] | None:
    """Replace every report's publish/receive logs by its input latency in ms
    ({min, p50, p99, max, n}: messages whose publish and receipt were both logged), and
    return the same over every message of the mission (None without logs: lockstep)."""
    published: dict[str, np.ndarray] = {}
    for rep in reports:
        for topic, text in (rep.pop("published_us", None) or {}).items():
            published[topic] = decode(text)
    pooled = []
    for rep in reports:
        received = rep.pop("received_us", None)
        if not received:
            continue
        lat = [_latencies(decode(text), published.get(topic)) for topic, text in received.items()]
        lat = np.concatenate(lat) / 1e3 if lat else np.empty(0)
        if lat.size:
            rep["latency_ms"] = _stats(lat)
            pooled.append(lat)
    return _stats(np.concatenate(pooled)) if pooled else None


def missed_periods(reports: list[dict[str, Any]], steps: int) -> tuple[int, int]:
    """Realtime: (periods the mission nodes missed, periods they had): a step run late,
    in a catch-up, is a missed period."""
    mission = [r for r in reports if r.get("role") in ("uav", "leader")]
    return sum(r.get("missed_periods", 0) for r in mission), len(mission) * steps


def _stats(lat: np.ndarray) -> dict[str, float]:
    return {"min": float(lat.min()), "p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)),
            "max": float(lat.max()), "n": int(lat.size)}


def _latencies(rx: np.ndarray, tx: np.ndarray | None) -> np.ndarray:
    if tx is None or tx.size != rx.size:  # its publisher's log is missing (a killed process)
        return np.empty(0, dtype=np.int64)
    both = (rx != MISSING) & (tx != MISSING)
    return rx[both] - tx[both]
