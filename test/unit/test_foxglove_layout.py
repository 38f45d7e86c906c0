"""docs/foxglove-layout.json: every panel, topic and message path it names exists in the graph.

Foxglove does not run here; what can break silently is a layout that names a topic, a field
or a frame the mission does not have (a plot that stays empty), so that is what is checked.
"""

from __future__ import annotations

import json
import re

import pytest
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

from conftest import ROOT
from uav_msgs_py.topics import CORRECTION_NAMES, MARKERS, WORLD_FRAME, XI_NAMES, all_topics

LAYOUT = json.loads((ROOT / "docs" / "foxglove-layout.json").read_text())
TYPES = get_typestore(Stores.ROS2_JAZZY)


def _panels(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def _script() -> tuple[list[str], str]:
    source = LAYOUT["userNodes"]["task_error"]["sourceCode"]
    inputs = re.findall(r'"(/[^"]+)"', re.search(r"export const inputs = \[(.*?)\];", source, re.S).group(1))
    output = re.search(r'export const output = "([^"]+)"', source).group(1)
    return inputs, output


def _resolve(type_name: str, fields: list[str]) -> None:
    """Walk a message path's fields through the message definitions; AssertionError if one is missing."""
    for i, part in enumerate(fields):
        name = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        assert name, part
        defs = dict(TYPES.fielddefs[type_name][1])
        assert name.group(1) in defs, f"{type_name} has no field {name.group(1)}"
        kind, detail = defs[name.group(1)]
        if kind == Nodetype.NAME:
            type_name = detail
        elif kind == Nodetype.SEQUENCE:
            assert name.group(2) is not None and i == len(fields) - 1, part  # an indexed number, last
        else:
            assert i == len(fields) - 1, part


def test_every_panel_of_the_tree_is_configured_and_the_3d_panel_shows_the_markers_in_world():
    assert sorted(_panels(LAYOUT["layout"])) == sorted(LAYOUT["configById"])
    three_d = LAYOUT["configById"]["3D!formation"]
    assert three_d["followTf"] == WORLD_FRAME and three_d["topics"][MARKERS]["visible"]


@pytest.mark.parametrize("panel", [p for p in LAYOUT["configById"] if p.startswith("Plot!")])
def test_every_plotted_path_is_a_field_of_a_recorded_topic(panel):
    topics = all_topics(6, lockstep=True)
    _, script_output = _script()
    paths = LAYOUT["configById"][panel]["paths"]
    assert paths
    for p in paths:
        topic, *fields = p["value"].split(".")
        if topic == script_output:
            assert fields and re.fullmatch(r"uav_\d+", fields[0]), p
            continue
        assert topic in topics, topic
        _resolve(topics[topic], fields)
        index = re.search(r"\[(\d+)\]$", p["value"])
        if topic == "/leader/correction":  # the label is the entry's name in the message
            assert p["label"] == CORRECTION_NAMES[int(index.group(1))]
        elif index:
            assert int(index.group(1)) < len(XI_NAMES)


def test_the_task_error_script_reads_recorded_topics_and_the_fields_it_uses():
    topics = all_topics(6, lockstep=True)
    inputs, _ = _script()
    assert inputs and all(t in topics for t in inputs)
    assert {t.rsplit("/", 1)[1] for t in inputs} == {"state", "desired"}
    _resolve(topics["/uav_1/state"], ["pose", "pose", "position", "x"])
    _resolve(topics["/uav_1/desired"], ["point", "x"])
