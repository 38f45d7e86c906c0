"""Read a mission bag back into arrays and score it, without any ROS install.

Uses rosbags' pure-Python reader (AnyReader). The bag directory carries the resolved
scenario (scenario.yaml) the mission ran, so a bag scores on its own.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uav_msgs_py.topics import LEADER_CORRECTION, LEADER_DESIRED, LEADER_REFERENCE, uav_topic
from uav_sim.config.reader import load_yaml
from uav_sim.config.scenario import ConfigError, Scenario, load_scenario
from uav_sim.core.health import Health, assess, connected_to_leader
from uav_sim.records.bag_checks import DUPLICATE_STEP, VALUE_REASONS, check_message, kinematic_tracks

SCENARIO_FILE = "scenario.yaml"


class BagError(ValueError):
    """A bag is missing, unreadable or incomplete; str() is the one-line message for users."""


@dataclass
class BagRecord:
    """Per-step arrays of a recorded mission (index k = mission time k dt)."""

    scenario: Scenario
    t: np.ndarray
    state: np.ndarray  # (K+1, n, 12)
    r_d: np.ndarray  # (K+1, n, 3)
    xi: np.ndarray  # (K+1, n, 6)
    zeta: np.ndarray  # (K+1, n, 6)
    xi_r: np.ndarray  # (K+1, 6)
    xi_c: np.ndarray
    dxi_c: np.ndarray
    ddxi_c: np.ndarray
    c_a: np.ndarray
    qp_status: np.ndarray
    counts: dict[str, int]  # accepted messages per topic (each fills one step: the first wins)
    skipped: dict[str, int] = field(default_factory=dict)  # rejected messages per topic (the sums of `rejected`)
    # topic -> steps the owner sent only non-finite or out-of-bounds values for (left NaN in the arrays)
    nonfinite: dict[str, list[int]] = field(default_factory=dict)
    # topic -> reason -> messages rejected (records.bag_checks: what the nodes would not have used)
    rejected: dict[str, dict[str, int]] = field(default_factory=dict)
    lost: frozenset[int] = frozenset()  # 0-based UAVs that did not fly every step (scored apart)
    gaps: dict[str, list[tuple[int, int]]] = field(default_factory=dict)  # node -> steps it did not publish

    @property
    def pos(self) -> np.ndarray:
        return self.state[:, :, :3]


def read_bag(bag: str | Path, lost: set[int] | None = None) -> BagRecord:
    """Load every project topic of a bag into per-step arrays (BagError when incomplete).

    Only what the nodes would accept is read (records.bag_checks: sender, sizes, finite values,
    bounds, a step within the mission, the first message of a step); the rest is counted in
    BagRecord.rejected, so messages mixed in by a second publisher change no metric.

    lost: 0-based UAVs that dropped out of the mission (a fault): their topics may end
    early (the missing steps stay NaN) and do not make the bag incomplete. None: those the
    bag's recorder marked in gaps.yaml (records.gaps: killed, respawned, rejoined after a pause).
    """
    bag = Path(bag)
    if not (bag / "metadata.yaml").is_file():
        raise BagError(f"{bag}: not a bag directory (no metadata.yaml)")
    try:
        scenario = load_scenario(bag / SCENARIO_FILE)
    except ConfigError as exc:
        raise BagError(f"{bag}: cannot use the bag's scenario: {exc}") from None
    n, K = scenario.n, scenario.steps
    gaps = _marked_gaps(bag, n)
    if lost is None:
        lost = {int(node.split("_")[1]) - 1 for node in gaps}
    steps = _StepArrays.empty(n, K)
    where = _topic_index(n)
    tracks = kinematic_tracks(scenario, ((t, kind) for t, (kind, _) in where.items()))
    counts, rejected, bad_values = _read_messages(bag, where, steps, int(round(scenario.dt * 1e9)), K, tracks,
                                                  _world_twist(bag))
    skipped = {t: sum(r.values()) for t, r in rejected.items()}
    nonfinite = _only_nonfinite(bad_values, where, steps)
    missing = [t for t in where if counts.get(t, 0) + len(nonfinite.get(t, ())) < K + 1 and where[t][1] not in lost]
    if missing:
        have = counts.get(missing[0], 0) + len(nonfinite.get(missing[0], ()))
        raise BagError(f"{bag}: incomplete bag: {missing[0]} has {have} of {K + 1} steps"
                       + (f" (and {len(missing) - 1} more topics short)" if len(missing) > 1 else ""))
    t = np.arange(K + 1) * scenario.dt
    lead = steps.lead
    return BagRecord(scenario, t, steps.state, steps.r_d, steps.xi, steps.zeta, lead["xi_r"], lead["xi_c"],
                     lead["dxi_c"], lead["ddxi_c"], lead["c_a"], steps.qp_status, counts, skipped, nonfinite,
                     rejected, frozenset(lost), gaps)


def _marked_gaps(bag: Path, n: int) -> dict[str, list[tuple[int, int]]]:
    """The gaps the recorder marked (records.gaps), checked against the scenario's UAVs."""
    from uav_msgs_py.topics import uav_name
    from uav_sim.records.gaps import read_gaps

    try:
        gaps = read_gaps(bag)
    except ValueError as exc:
        raise BagError(f"{bag}: {exc}") from None
    names = {uav_name(i) for i in range(n)}
    unknown = sorted(set(gaps) - names)
    if unknown:
        raise BagError(f"{bag}: gaps.yaml names {unknown[0][:40]!r}, which is not a UAV of the bag's scenario")
    return gaps


@dataclass
class _StepArrays:
    """The arrays read_bag fills, NaN until a message of that step comes."""

    state: np.ndarray  # (K+1, n, 12)
    r_d: np.ndarray  # (K+1, n, 3)
    xi: np.ndarray  # (K+1, n, 6)
    zeta: np.ndarray  # (K+1, n, 6)
    lead: dict[str, np.ndarray]  # xi_r, xi_c, dxi_c, ddxi_c, c_a: (K+1, 6) each
    qp_status: np.ndarray  # (K+1,)

    @classmethod
    def empty(cls, n: int, K: int) -> _StepArrays:
        return cls(np.full((K + 1, n, 12), np.nan), np.full((K + 1, n, 3), np.nan), np.full((K + 1, n, 6), np.nan),
                   np.full((K + 1, n, 6), np.nan),
                   {name: np.full((K + 1, 6), np.nan) for name in ("xi_r", "xi_c", "dxi_c", "ddxi_c", "c_a")},
                   np.zeros(K + 1, dtype=np.int64))

    def of(self, kind: str) -> np.ndarray:
        """The array a topic kind fills (a leader topic: its first value)."""
        return {"state": self.state, "desired": self.r_d, "consensus": self.xi, "maxdist": self.zeta,
                "leader_desired": self.lead["xi_r"], "leader_reference": self.lead["xi_c"],
                "leader_correction": self.lead["c_a"]}[kind]


def _topic_index(n: int) -> dict[str, tuple[str, int | None]]:
    """topic -> (kind, UAV index or None for the leader's) of every topic read_bag reads."""
    where: dict[str, tuple[str, int | None]] = {}
    for i in range(n):
        for kind in ("state", "desired", "consensus", "maxdist"):
            where[uav_topic(i, kind)] = (kind, i)
    where.update({LEADER_DESIRED: ("leader_desired", None), LEADER_REFERENCE: ("leader_reference", None),
                  LEADER_CORRECTION: ("leader_correction", None)})
    return where


def _world_twist(bag: Path) -> bool:
    """Whether the bag's states have the world twist of the bags written before the body-twist
    convention: their metadata.yaml does not name the convention (splitbag.CUSTOM_DATA)."""
    from uav_sim.records.splitbag import CUSTOM_DATA, ODOMETRY_TWIST_KEY

    try:
        info = load_yaml(bag / "metadata.yaml")["rosbag2_bagfile_information"]
    except (ConfigError, KeyError, TypeError) as exc:
        raise BagError(f"{bag}: unusable metadata.yaml ({exc})") from None
    custom = info.get("custom_data") if isinstance(info, dict) else None
    return not isinstance(custom, dict) or custom.get(ODOMETRY_TWIST_KEY) != CUSTOM_DATA[ODOMETRY_TWIST_KEY]


def _read_messages(bag: Path, where: dict[str, tuple[str, int | None]], steps: _StepArrays, dt_ns: int, K: int,
                   tracks: dict[str, Any], world_twist: bool = False
                   ) -> tuple[dict[str, int], dict[str, dict[str, int]], dict[str, set[int]]]:
    """Fill `steps` from the bag with what the nodes would accept (records.bag_checks; the kinematic check of
    `tracks`): (accepted per topic, rejected per topic and reason, steps the owner sent only non-finite or
    out-of-bounds values for)."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.serde import SerdeError
    from rosbags.typesys import Stores, get_typestore

    from uav_msgs_py.topics import expected_sender

    counts: dict[str, int] = {}
    rejected: dict[str, dict[str, int]] = {}
    bad_values: dict[str, set[int]] = {t: set() for t in where}
    owner = {t: expected_sender(t) for t in where}
    filled = {t: np.zeros(K + 1, dtype=bool) for t in where}  # first wins (bag_checks)
    pending: dict[str, list[tuple[int, int, Any]]] = {}  # tracked topic -> (step, arrival, value)
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            conns = [c for c in reader.connections if c.topic in where]
            for conn, _, raw in reader.messages(connections=conns):
                topic = conn.topic
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except (AnyReaderError, SerdeError):  # malformed bytes someone published: recorded, not read
                    _count(rejected, topic, "wrong_size")
                    continue
                kind, i = where[topic]
                tracked = topic in tracks  # its duplicates and its kinematics are judged once all is read
                taken = _never if tracked else filled[topic].__getitem__
                reason, k, value = check_message(msg, kind, owner[topic], dt_ns, K, taken, world_twist)
                if reason is not None:
                    _count(rejected, topic, reason)
                    if reason in VALUE_REASONS:  # by the owner's name; a finite value may still come
                        bad_values[topic].add(int(k))
                elif tracked:
                    pending.setdefault(topic, []).append((k, len(pending.get(topic, ())), value))
                else:
                    _accept(steps, where[topic], topic, k, value, filled, counts)
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several types for damaged files
        reason = " ".join(str(exc).split())  # the readers' messages can span lines: one line here
        raise BagError(f"{bag}: cannot read the bag ({type(exc).__name__}: {reason})") from None
    for topic, candidates in pending.items():
        # in step order, and in arrival order within a step: what a node held when it computed, whatever the
        # bag's log times are (a forgery stamped ahead cannot seed the track before the owner's steps)
        for k, _, value in sorted(candidates, key=lambda c: c[:2]):
            reason = DUPLICATE_STEP if filled[topic][k] else tracks[topic].check(k, value[0], value[1])
            if reason is not None:
                _count(rejected, topic, reason)
                if reason == "kinematic":  # an estimate that jumped: the owner's own if no other came (blew up)
                    bad_values[topic].add(int(k))
            else:
                _accept(steps, where[topic], topic, k, value, filled, counts)
    return counts, rejected, bad_values


def _never(_: int) -> bool:
    return False


def _accept(steps: _StepArrays, where: tuple[str, int | None], topic: str, k: int, value: Any,
            filled: dict[str, np.ndarray], counts: dict[str, int]) -> None:
    filled[topic][k] = True
    counts[topic] = counts.get(topic, 0) + 1
    _store(steps, where[0], where[1], k, value)


def _count(rejected: dict[str, dict[str, int]], topic: str, reason: str) -> None:
    per_topic = rejected.setdefault(topic, {})
    per_topic[reason] = per_topic.get(reason, 0) + 1


def _store(steps: _StepArrays, kind: str, i: int | None, k: int, value) -> None:
    """Put an accepted message's value (bag_checks.check_value) into its step."""
    if kind in ("state", "desired", "maxdist"):
        steps.of(kind)[k, i] = value
    elif kind == "consensus":
        steps.xi[k, i] = value[0]
    elif kind == "leader_desired":
        steps.lead["xi_r"][k] = value[0]
    elif kind == "leader_reference":
        lead = steps.lead
        lead["xi_c"][k], lead["dxi_c"][k], lead["ddxi_c"][k] = value
    else:
        steps.lead["c_a"][k], _, steps.qp_status[k] = value


def _only_nonfinite(bad_values: dict[str, set[int]], where: dict[str, tuple[str, int | None]],
                    steps: _StepArrays) -> dict[str, list[int]]:
    """topic -> the steps its owner sent only non-finite or out-of-bounds values for.

    Such a step is there, as NaN (a run that blew up is unhealthy, not an incomplete bag); one
    with a finite value too was someone else's.
    """
    nonfinite = {}
    for t, ks in bad_values.items():
        kind, i = where[t]
        values = steps.of(kind) if i is None else steps.of(kind)[:, i]
        only_bad = sorted(k for k in ks if np.isnan(values[k]).all())  # no finite value came for it
        if only_bad:
            nonfinite[t] = only_bad
    return nonfinite


def bag_health(r: BagRecord, lost: set[int] = frozenset()) -> Health:
    """uav_sim.core.health.assess of a recorded mission, over the UAVs not `lost` (a lost UAV's
    missing steps are NaN, not a failure), but for the separation, which counts every UAV at the
    steps it flew; the estimates must agree among those still linked to the virtual leader
    through them (one cut off by a loss holds its own)."""
    s = r.scenario
    keep = [i for i in range(s.n) if i not in lost]
    linked = connected_to_leader(s.graph.adjacency, s.graph.leader_links, keep)
    return assess(s, r.state[:, keep], r.r_d[:, keep], r.xi[:, keep], (r.xi_c, r.dxi_c, r.ddxi_c), r.qp_status,
                  spread_of=[keep.index(i) for i in linked], uav_ids=keep, everyone=r.state if lost else None)
