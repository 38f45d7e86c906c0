"""`uav-formation topic pub`: a message built from YAML values, heard by a subscriber in another
process; values that do not fit the type are one line of error and exit 2, before any node."""

from __future__ import annotations

import math
import re

import pytest

from conftest import domain_env, foreign_publisher, heard_messages, listener_program, run_cli, run_cli_process
from uav_sim.config.scenario import ConfigError
from uav_sim.ros.introspect.publish import build_message, parse_values

pytestmark = [pytest.mark.ros]

LISTENER = listener_program("sensor_msgs.msg.JointState",
                            '{"frame_id": msg.header.frame_id, "sec": msg.header.stamp.sec, "name": list(msg.name), '
                            '"position": [repr(x) for x in msg.position]}')


@pytest.mark.slow
def test_published_messages_are_heard_with_their_values_by_another_process(ros_domain, tmp_path):
    heard = tmp_path / "heard.json"
    values = "{header: {frame_id: uav_2, stamp: {sec: 7}}, name: [x, y], position: [1.5, .nan]}"
    with foreign_publisher(LISTENER, ros_domain, str(heard), "/probe") as domain:
        r = run_cli_process(["topic", "pub", "/probe", "sensor_msgs/msg/JointState", values, "-t", "3", "-r", "20",
                             "--domain", str(domain)], timeout=60, env=domain_env(domain))
        assert r.code == 0, r.err
        got = heard_messages(heard, 3)
    assert len(got) == 3 and all(m == got[0] for m in got)
    assert got[0] == {"frame_id": "uav_2", "sec": 7, "name": ["x", "y"], "position": ["1.5", "nan"]}
    assert r.out.startswith("Waiting for at least 1 matching subscription(s)...\npublisher: beginning loop\n")
    assert [int(k) for k in re.findall(r"^publishing #(\d+): sensor_msgs\.msg\.JointState\(", r.out, re.M)] == [1, 2, 3]


def test_values_build_nested_messages_and_sequences_of_messages():
    from diagnostic_msgs.msg import DiagnosticArray

    msg = build_message(DiagnosticArray, parse_values(
        "{header: {frame_id: w}, status: [{name: a, level: 2, values: [{key: k, value: v}]}, {name: b}]}"))
    assert msg.header.frame_id == "w" and [s.name for s in msg.status] == ["a", "b"]
    assert msg.status[0].level == b"\x02"  # a byte field from its number
    assert msg.status[0].values[0].key == "k" and msg.status[1].values == []
    from sensor_msgs.msg import JointState

    js = build_message(JointState, parse_values("{position: [1, 2.5, -.inf]}"))
    assert list(js.position[:2]) == [1.0, 2.5] and math.isinf(js.position[2])
    assert build_message(JointState, parse_values("")) == JointState()


@pytest.mark.parametrize("values, message", [
    ("{nope: 1}", "has no field 'nope'"),
    ("{header: {frame_idx: a}}", "header.frame_idx"),
    ("{header: 3}", "must be a mapping of Header's fields"),
    ("{name: 3}", "does not fit this field"),
    ("{header: {stamp: {sec: 99999999999}}}", "header.stamp.sec"),
    ("[1, 2]", "must be a YAML mapping"),
    ("{a: [unclosed", "invalid YAML"),
    ("a: &x [*x]", "values"),  # a self-referencing alias: refused by the limited loader
])
def test_values_that_do_not_fit_the_type_are_a_config_error(values, message):
    from sensor_msgs.msg import JointState

    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("[", r"\[")):
        build_message(JointState, parse_values(values))


@pytest.mark.parametrize("argv, message", [
    (["/p", "sensor_msgs/msg/JointState", "{nope: 1}"], "has no field 'nope'"),
    (["/p", "no_msgs/msg/Nothing"], "not a message type installed here"),
    (["/p", "std_msgs/msg/String", "-r", "0"], "--rate"),
    (["/p", "std_msgs/msg/String", "-t", "0"], "--times"),
    (["/p", "std_msgs/msg/String", "--qos-depth", "0"], "--qos-depth"),
])
def test_bad_pub_arguments_are_one_line_and_exit_2_before_any_node(argv, message, capsys):
    r = run_cli(["topic", "pub", *argv, "--domain", "0"], capsys)
    assert r.code == 2 and message in r.err and len(r.err.strip().splitlines()) == 1, r.err
