"""What viewers need: the URDF, and /tf, /tf_static and /robot_description in offline and live bags, read back with the
official mcap and mcap-ros2-support readers and with rosbags."""

from __future__ import annotations

from dds_domains import free_domain

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.model.params import PayloadParams, RobotParams
from evarobot_lowlevel.description.urdf import robot_urdf

from test_nodes_harness import dds_env

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']


def _decoded(bag: Path) -> dict[str, list]:
    """topic -> [(log time ns, decoded message, raw CDR)] with the official readers."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    for path in sorted(bag.glob('*.mcap')):
        with path.open('rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in reader.iter_decoded_messages():
                out.setdefault(channel.topic, []).append((message.log_time, decoded, bytes(message.data)))
    return out


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def _check_view(bag: Path, robot: RobotParams, prefix: str = '') -> None:
    """/tf: one message per /odom at its time, odom -> base_link its pose, the wheels turned as joint_states
    say, every frame with `prefix`; /robot_description once, a URDF with the wheel joints; rosbags reads every
    message."""
    topics = _decoded(bag)
    odom, tf = topics[f'/{prefix}odom'], topics['/tf']
    assert [t for t, *_ in tf] == [t for t, *_ in odom] and len(tf) > 10
    js = {t: m for t, m, _ in topics[f'/{prefix}joint_states']}
    half = 0.5 * robot.wheel_separation_m
    for (_, o, _), (_, m, _) in zip(odom, tf):
        base, left, right = m.transforms
        assert (base.header.frame_id, base.child_frame_id) == (f'{prefix}odom', f'{prefix}base_link')
        assert (o.header.frame_id, o.child_frame_id) == (f'{prefix}odom', f'{prefix}base_link')
        assert (base.header.stamp.sec, base.header.stamp.nanosec) == (o.header.stamp.sec, o.header.stamp.nanosec)
        p = o.pose.pose
        assert (base.transform.translation.x, base.transform.translation.y) == (p.position.x, p.position.y)
        assert _yaw(base.transform.rotation) == pytest.approx(_yaw(p.orientation), abs=1e-12)
        assert [(t.header.frame_id, t.child_frame_id) for t in (left, right)] == [
            (f'{prefix}base_link', f'{prefix}left_wheel_link'), (f'{prefix}base_link', f'{prefix}right_wheel_link')]
        assert (left.transform.translation.y, right.transform.translation.y) == (half, -half)
        stamp = o.header.stamp.sec * 1_000_000_000 + o.header.stamp.nanosec
        if stamp in js:  # the wheel angle is the joint's position (a rotation about y)
            for t, position in zip((left, right), js[stamp].position):
                angle = 2.0 * math.atan2(t.transform.rotation.y, t.transform.rotation.w)
                assert math.remainder(angle - position, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    (t_description, description, _), = topics[f'/{prefix}robot_description']
    root = ET.fromstring(description.data)
    assert {j.get('name') for j in root.iter('joint')} >= {'left_wheel_joint', 'right_wheel_joint'}
    # /tf_static: the URDF's fixed joints (caster, payload) with the description, at its time, frames prefixed.
    (t_static, static, _), = topics['/tf_static']
    assert t_static == t_description
    fixed = {j.find('child').get('link'): j for j in root.iter('joint') if j.get('type') == 'fixed'}
    assert set(fixed) == {'caster_link', 'payload_link'}
    assert sorted((t.header.frame_id, t.child_frame_id) for t in static.transforms) == [
        (f'{prefix}base_link', f'{prefix}caster_link'), (f'{prefix}base_link', f'{prefix}payload_link')]
    for t in static.transforms:
        xyz = [float(v) for v in fixed[t.child_frame_id[len(prefix):]].find('origin').get('xyz').split()]
        assert [t.transform.translation.x, t.transform.translation.y, t.transform.translation.z] == xyz
        assert (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w) == (
            0.0, 0.0, 0.0, 1.0)
        assert t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec == t_static
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)


def test_urdf_places_the_wheels_and_the_payload_from_the_parameters() -> None:
    robot = RobotParams(wheel_separation_m=0.4, wheel_radius_m=0.1, mass_kg=12.0)
    root = ET.fromstring(robot_urdf(robot, PayloadParams(mass_kg=5.0, com_x_m=-0.1)))
    links = {link.get('name'): link for link in root.iter('link')}
    assert set(links) == {'base_link', 'left_wheel_link', 'right_wheel_link', 'caster_link', 'payload_link'}
    joints = {j.get('name'): j for j in root.iter('joint')}
    for name, y in (('left_wheel_joint', 0.2), ('right_wheel_joint', -0.2)):
        assert joints[name].get('type') == 'continuous'
        assert [float(v) for v in joints[name].find('origin').get('xyz').split()] == [0.0, y, 0.1]
        assert joints[name].find('axis').get('xyz') == '0 1 0'
    assert float(joints['payload_joint'].find('origin').get('xyz').split()[0]) == -0.1
    assert float(links['payload_link'].find('inertial/mass').get('value')) == 5.0
    assert float(links['base_link'].find('inertial/mass').get('value')) == 12.0
    # No payload: no mass in its link (a zero mass is invalid for some URDF parsers).
    empty = ET.fromstring(robot_urdf())
    assert next(link for link in empty.iter('link') if link.get('name') == 'payload_link').find('inertial') is None


def test_sim_bag_has_tf_for_every_odom_and_the_robot_description(tmp_path: Path) -> None:
    """`evarobot sim --bag` (written piece by piece) and `write_sim_bag` of the same run."""
    from evarobot_lowlevel.sim.output.write import write_sim_bag
    from evarobot_lowlevel.sim.params import load_scenario
    from evarobot_lowlevel.sim.run import simulate

    overrides = {'sim.duration_s': 2.0, 'robot.wheel_separation_m': 0.35}
    run = subprocess.run([*EVAROBOT, 'sim', '--duration', '2', '--bag', str(tmp_path / 'stream'),
                          '--set', 'robot.wheel_separation_m=0.35'], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    write_sim_bag(tmp_path / 'whole', simulate(load_scenario(None, overrides)))
    for name in ('stream', 'whole'):
        _check_view(tmp_path / name, RobotParams(wheel_separation_m=0.35))
    streamed, whole = _decoded(tmp_path / 'stream'), _decoded(tmp_path / 'whole')
    for topic in ('/tf', '/robot_description', '/tf_static'):
        assert [(t, raw) for t, _, raw in streamed[topic]] == [(t, raw) for t, _, raw in whole[topic]]


def test_fast_and_plain_encoders_write_the_same_tf() -> None:
    from evarobot_lowlevel.sim.output import common as sim_common, fast as sim_fast, plain as sim_plain
    from evarobot_lowlevel.sim.params import load_scenario
    from evarobot_lowlevel.sim.run import simulate

    log = simulate(load_scenario(None, {'sim.duration_s': 0.3, 'trajectory.kind': 'circle'}))
    tm = sim_common.times(log)
    fast, plain = sim_fast.encode(log, tm), sim_plain.encode(log, tm)
    for topic in ('/tf', '/robot_description', '/tf_static'):
        assert [bytes(m) for m in fast[topic][1]] == plain[topic][1]
        assert np.array_equal(fast[topic][0], plain[topic][0])


def test_recorder_tf_is_the_offline_tf() -> None:
    """The recorder's /tf from raw /odom and joint_states (nodes/tf_view.py) is byte for byte the sim bag's."""
    pytest.importorskip('rclpy')
    from evarobot_lowlevel.sim.output import common as sim_common, fast as sim_fast
    from evarobot_lowlevel.nodes.tf_view import OdomTf
    from evarobot_lowlevel.sim.params import load_scenario
    from evarobot_lowlevel.sim.run import simulate

    log = simulate(load_scenario(None, {'sim.duration_s': 0.3, 'trajectory.kind': 'circle',
                                        'robot.wheel_radius_m': 0.09}))
    tm = sim_common.times(log)
    series = sim_fast.encode(log, tm)
    tf = OdomTf()
    static = tf.robot_description(series['/robot_description'][1][0], int(series['/tf_static'][0][0]))
    assert static == bytes(series['/tf_static'][1][0])
    assert OdomTf().robot_description(b'\x00\x01\x00\x00\x05\x00\x00\x00<no>\x00') is None
    js_raw = series['/joint_states'][1]
    for k, (row, raw) in enumerate(zip(tm.slow_rows, series['/odom'][1])):
        tf.joint_states(bytes(js_raw[row]))
        t_ns, out = tf.odom(bytes(raw))
        assert t_ns == series['/tf'][0][k] and out == bytes(series['/tf'][1][k])
    assert tf.odom(b'\x00\x01\x00\x00garbage') is None and tf.skipped == 1


@pytest.mark.timeout(600)
def test_live_bag_has_tf_for_every_odom_and_the_robot_description(tmp_path: Path) -> None:
    pytest.importorskip('rclpy')
    domain = free_domain()
    bag = tmp_path / 'live'
    run = subprocess.run([*EVAROBOT, 'run', '--duration', '3', '--quiet', '--bag', str(bag)],
                         capture_output=True, text=True, timeout=540, env=dds_env(domain))
    assert run.returncode == 0, run.stderr[-3000:]
    _check_view(bag, RobotParams())


@pytest.mark.timeout(600)
def test_namespaced_live_bag_has_tf_in_the_robots_frames(tmp_path: Path) -> None:
    """`--namespace robot1`: /odom, /ground_truth, the reference and /tf in robot1/odom and robot1/base_link."""
    pytest.importorskip('rclpy')
    bag = tmp_path / 'live'
    run = subprocess.run([*EVAROBOT, 'run', '--duration', '2', '--quiet', '--namespace', 'robot1', '--bag', str(bag)],
                         capture_output=True, text=True, timeout=540, env=dds_env(free_domain()))
    assert run.returncode == 0, run.stderr[-3000:]
    _check_view(bag, RobotParams(), 'robot1/')
    topics = _decoded(bag)
    assert {(m.header.frame_id, m.child_frame_id) for _, m, _ in topics['/robot1/ground_truth']} == {
        ('robot1/odom', 'robot1/base_link')}
    reference = topics['/robot1/reference/pose'] + topics['/robot1/reference/path']
    assert {m.header.frame_id for _, m, _ in reference} == {'robot1/odom'}


def test_frame_prefix_of_a_namespace() -> None:
    from evarobot_lowlevel.interfaces import contract, view

    assert [contract.frame_prefix(ns) for ns in ('', '/', '/robot1', 'robot1/', '/a/b')] == [
        '', '', 'robot1/', 'robot1/', 'a/b/']
    assert view.transforms('r/')[0] == ('r/odom', 'r/base_link') and view.transforms() == view.TRANSFORMS


def test_play_leaves_out_tf_without_tf2_msgs_and_refuses_it_by_name(tmp_path: Path) -> None:
    """`evarobot play` of a bag with /tf where tf2_msgs is not installed plays the rest and says so; asked
    for /tf by name it refuses in one line."""
    pytest.importorskip('rclpy')
    import importlib.util

    if importlib.util.find_spec('tf2_msgs') is not None:
        pytest.skip('tf2_msgs is installed: /tf is played')
    bag = tmp_path / 'bag'
    made = subprocess.run([*EVAROBOT, 'sim', '--duration', '0.5', '--bag', str(bag)], capture_output=True, text=True,
                          timeout=600)
    assert made.returncode == 0, made.stderr
    env = dds_env(free_domain())
    play = subprocess.run([*EVAROBOT, 'play', str(bag), '--rate', '5'], capture_output=True, text=True, timeout=300,
                          env=env)
    assert play.returncode == 0, play.stderr
    assert 'note: not playing /tf: message type tf2_msgs/msg/TFMessage is not installed' in play.stderr
    assert '/robot_description 1' in play.stdout and '/tf ' not in play.stdout, play.stdout
    refused = subprocess.run([*EVAROBOT, 'play', str(bag), '--topics', '/tf'], capture_output=True, text=True,
                             timeout=300, env=env)
    assert refused.returncode == 2 and 'Traceback' not in refused.stderr, refused.stderr
    assert 'cannot publish /tf: message type tf2_msgs/msg/TFMessage is not installed' in refused.stderr


@pytest.mark.timeout(10)
def test_fixed_joints_of_a_urdf_with_a_turned_joint_and_of_no_urdf() -> None:
    from evarobot_lowlevel.interfaces import view

    urdf = ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="fixed"><parent link="a"/>'
            '<child link="b"/><origin xyz="1 2 3" rpy="0 0 1.5707963267948966"/></joint></robot>')
    (parent, child, xyz, quat), = view.fixed_joints(urdf)
    assert (parent, child, xyz) == ('a', 'b', (1.0, 2.0, 3.0))
    assert quat == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)), abs=1e-15)
    roll = view.fixed_joints(urdf.replace('rpy="0 0 1.5707963267948966"', 'rpy="1.0 0 0"'))[0][3]
    assert roll == pytest.approx((math.sin(0.5), 0.0, 0.0, math.cos(0.5)), abs=1e-15)
    assert view.fixed_joints('not xml') is None
    assert view.fixed_joints(urdf.replace('xyz="1 2 3"', 'xyz="1 nan 3"')) is None
