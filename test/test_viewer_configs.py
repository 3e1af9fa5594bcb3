"""The shipped viewer configurations (rviz/evarobot.rviz, foxglove/evarobot.json) name only contract topics,
with the message types their displays expect, and only fields those types have."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from evarobot_lowlevel.interfaces import contract

ROOT = Path(__file__).resolve().parents[1]
# The message type each RViz display class shows.
RVIZ_TYPES = {
    'rviz_default_plugins/Odometry': 'nav_msgs/msg/Odometry',
    'rviz_default_plugins/Pose': 'geometry_msgs/msg/PoseStamped',
    'rviz_default_plugins/RobotModel': 'std_msgs/msg/String',
}
NUMBERS = {'float64', 'float32', 'int8', 'int16', 'int32', 'int64', 'uint8', 'uint16', 'uint32', 'uint64'}


def field_type(msgtype: str, path: str) -> str:
    """The type of field `path` (dotted, as in a Foxglove message path) of `msgtype`: a message type or a
    base type name; KeyError if there is no such field."""
    ts = contract.typestore()
    current: object = msgtype
    for name in path.split('.'):
        fields = dict(ts.fielddefs[current][1])  # type: ignore[index]
        _, spec = fields[name]
        current = spec if isinstance(spec, str) else spec[0]
        if not isinstance(current, str):  # a sequence or array: its element type
            current = current[1] if isinstance(current[1], str) else current[1][0]
    return current  # type: ignore[return-value]


def _rviz_topics() -> list[tuple[str, str, str]]:
    """(display class, topic, its display's message type) of every RViz display with a topic."""
    doc = yaml.safe_load((ROOT / 'rviz' / 'evarobot.rviz').read_text())
    out = []
    for display in doc['Visualization Manager']['Displays']:
        for key in ('Topic', 'Description Topic'):
            if key in display:
                out.append((display['Class'], display[key]['Value'], RVIZ_TYPES[display['Class']]))
    return out


def _foxglove_paths() -> list[tuple[str, str]]:
    """(topic, field path or '') of every topic and message path of the Foxglove layout."""
    layout = json.loads((ROOT / 'foxglove' / 'evarobot.json').read_text())
    out = []
    for panel, config in layout['configById'].items():
        for topic in config.get('topics', {}):
            out.append((topic, ''))
        if 'topicToRender' in config:
            out.append((config['topicToRender'], ''))
        for series in [*config.get('paths', []), *([config['xAxisPath']] if 'xAxisPath' in config else [])]:
            topic, _, field = series['value'].partition('.')
            out.append((topic, field))
    panels = set(re.findall(r'"([\w]+![\w]+)"', json.dumps(layout['layout'])))
    assert panels == set(layout['configById']), 'a panel of the layout has no config, or a config no panel'
    return out


@pytest.mark.timeout(30)
def test_rviz_config_names_contract_topics_of_its_displays_types() -> None:
    topics = _rviz_topics()
    assert {t for _, t, _ in topics} >= {'/odom', '/reference/pose', '/robot_description'}
    for cls, topic, msgtype in topics:
        assert topic in contract.KNOWN, (cls, topic)
        assert contract.KNOWN[topic].msgtype == msgtype, (cls, topic)
    doc = yaml.safe_load((ROOT / 'rviz' / 'evarobot.rviz').read_text())
    assert doc['Visualization Manager']['Global Options']['Fixed Frame'] == contract.ODOM_FRAME
    robot = next(d for d in doc['Visualization Manager']['Displays'] if d['Class'].endswith('/RobotModel'))
    assert robot['Description Topic']['Durability Policy'] == 'Transient Local'  # robot_description is latched
    classes = {d['Class'] for d in doc['Visualization Manager']['Displays']}
    assert 'rviz_default_plugins/TF' in classes and '/tf' in contract.KNOWN


@pytest.mark.timeout(30)
def test_foxglove_layout_names_contract_topics_and_their_fields() -> None:
    paths = _foxglove_paths()
    assert {t for t, _ in paths} >= {'/odom', '/reference/pose', '/robot_description', '/estimator/payload_mass',
                                     '/diagnostics'}
    for topic, field in paths:
        assert topic in contract.KNOWN, topic
        if field:  # a plotted field: it exists, and is a number
            assert field_type(contract.KNOWN[topic].msgtype, field) in NUMBERS, (topic, field)


@pytest.mark.timeout(30)
def test_field_type_refuses_a_field_the_type_lacks() -> None:
    assert field_type('nav_msgs/msg/Odometry', 'pose.pose.position.x') == 'float64'
    with pytest.raises(KeyError):
        field_type('nav_msgs/msg/Odometry', 'pose.position.x')
