"""Live /tf from plant_node: published beside /odom where tf2_msgs imports, and nothing (said once) where not."""

from __future__ import annotations

import importlib.util
import math

import pytest

from dds_domains import free_domain
from test_nodes_harness import Nodes, Probe

HAS_TF2_MSGS = importlib.util.find_spec('tf2_msgs') is not None
# async: the plant steps on its wall timer without a controller (lockstep would wait for each command)
PLANT = {'mode': 'async', 'sim.duration_s': 3.0, 'wait_for_subscribers': 0, 'at_end': 'hold'}


def _start(tmp_path, probe_topics):
    domain = free_domain()
    probe = Probe(domain)
    nodes = Nodes(domain, tmp_path)
    for subscribe in probe_topics:
        subscribe(probe)
    nodes.start('plant_node', PLANT, '--log-level', 'plant:=debug')
    return nodes, probe


@pytest.mark.timeout(90)
@pytest.mark.skipif(HAS_TF2_MSGS, reason='tf2_msgs is importable: the plant publishes /tf (the other test)')
def test_no_live_tf_without_tf2_msgs(tmp_path):
    from nav_msgs.msg import Odometry

    from evarobot_lowlevel.nodes.qos import SLOW_QOS

    odom: list[Odometry] = []
    nodes, probe = _start(tmp_path, [lambda p: p.node.create_subscription(Odometry, 'odom', odom.append, SLOW_QOS)])
    try:
        assert probe.spin_until(lambda: len(odom) >= 20, 60.0), nodes.log('plant_node')
        assert probe.node.get_publishers_info_by_topic('/odom')
        assert probe.node.get_publishers_info_by_topic('/tf') == []
        said = [line for line in nodes.log('plant_node').splitlines() if 'tf2_msgs is not importable' in line]
        assert len(said) == 1 and 'DEBUG' in said[0], nodes.log('plant_node')[-2000:]
    finally:
        nodes.stop()
        probe.close()


@pytest.mark.timeout(90)
@pytest.mark.skipif(not HAS_TF2_MSGS, reason='tf2_msgs is not importable (not among the PyPI ROS packages)')
def test_live_tf_beside_odom(tmp_path):
    from nav_msgs.msg import Odometry
    from tf2_msgs.msg import TFMessage

    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import SLOW_QOS

    odom: dict[int, Odometry] = {}
    tf: list[TFMessage] = []
    nodes, probe = _start(tmp_path, [
        lambda p: p.node.create_subscription(Odometry, 'odom', lambda m: odom.update(
            {messages.ns_of(m.header.stamp): m}), SLOW_QOS),
        lambda p: p.node.create_subscription(TFMessage, '/tf', tf.append, SLOW_QOS)])
    try:
        assert probe.spin_until(lambda: len(tf) >= 50, 60.0), nodes.log('plant_node')
        matched = 0
        for msg in tf:
            frames = [(t.header.frame_id, t.child_frame_id) for t in msg.transforms]
            assert frames == [('odom', 'base_link'), ('base_link', 'left_wheel_link'),
                              ('base_link', 'right_wheel_link')]
            base = msg.transforms[0]
            o = odom.get(messages.ns_of(base.header.stamp))
            if o is None:
                continue
            matched += 1
            assert base.transform.translation.x == o.pose.pose.position.x
            assert base.transform.translation.y == o.pose.pose.position.y
            assert math.isclose(base.transform.rotation.z, o.pose.pose.orientation.z, abs_tol=1e-12)
            assert math.isclose(base.transform.rotation.w, o.pose.pose.orientation.w, abs_tol=1e-12)
        assert matched >= 40
    finally:
        nodes.stop()
        probe.close()
