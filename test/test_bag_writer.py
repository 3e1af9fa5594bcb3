"""write_sim_bag: byte-exact fast encoding, read-back with rosbags and rclpy, atomic and interrupt-safe writes."""

from __future__ import annotations

from dds_domains import free_domain

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(free_domain(keep=True))

import importlib
import signal
import subprocess

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.sim.output import fast as sim_fast, plain as sim_plain
from evarobot_lowlevel.sim.output.common import times
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.bag.writer import atomic_bag
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.errors import BagError

from conftest import PYTHON, ROOT, wait_for_partial  # noqa: E402

PY = PYTHON


@pytest.fixture(scope='module')
def log():
    """0.5 s at 1 ms with a payload change at 0.3 s."""
    return synthetic_log(1.2, 1e-3, payload_at_s=0.3, seed=3)


def expected_counts(log) -> dict[str, int]:
    n = len(log.time_s)
    slow = len(range(0, n, 20))
    k = len(log.estimates.time_s)
    return {
        '/clock': n, '/cmd_vel': n, '/joint_states': n, '/wheel_voltage': n,
        '/odom': slow, '/ground_truth': slow, '/reference/pose': slow,
        '/plant/true_inertia': len(log.true_inertia),
        '/estimator/inertia': k, '/estimator/payload_mass': k, '/estimator/prediction_error': k,
        '/diagnostics': 2,  # estimates from 0.02 s to 1.2 s: at 0.02 s and 1.02 s
        '/tf': slow, '/robot_description': 1, '/tf_static': 1,  # for viewers (interfaces/view.py): one TFMessage per /odom
    }


def test_fast_encoding_is_byte_identical_to_typestore(log):
    tm = times(log)
    fast, plain = sim_fast.encode(log, tm), sim_plain.builders(log, tm)
    ts = contract.typestore()
    assert set(fast) == set(contract.SIM_BAG)
    for topic, (t_ns, msgs) in fast.items():
        t_plain, build = plain[topic]
        np.testing.assert_array_equal(t_ns, t_plain)
        assert len(msgs) == len(t_ns) > 0, topic
        for i in sorted({0, len(t_ns) // 2, len(t_ns) - 1} | ({1} if len(t_ns) > 1 else set())):
            ref = bytes(ts.serialize_cdr(build(i), contract.SIM_BAG[topic].msgtype))
            assert bytes(msgs[i]) == ref, f'{topic}[{i}]'


def test_layout_alignment_with_odd_strings():
    """Odd string lengths force padding before float64s; compare with the typestore on random values."""
    from evarobot_lowlevel.interfaces import layouts
    ts = contract.typestore()
    t = ts.types
    rng = np.random.default_rng(1)
    for frame, names in [('a', ['j']), ('abcdefg', ['x1', 'yy2', 'zzz3']), ('', [])]:
        pos = rng.standard_normal(3)
        lay = layouts.joint_state(frame, names, 3, 0, 1)
        raw = lay.encode(1, {'header.stamp.sec': 7, 'header.stamp.nanosec': 5, 'position': pos, 'velocity': 0.0,
                             'effort': [[2.5]]})
        msg = t['sensor_msgs/msg/JointState'](
            header=t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](sec=7, nanosec=5), frame_id=frame),
            name=names, position=pos, velocity=np.zeros(0), effort=np.array([2.5]))
        assert raw[0].tobytes() == bytes(ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState')), (frame, names)
        assert lay.matches(raw).all()
        back = lay.decode(raw)
        np.testing.assert_array_equal(back['position'][0], pos)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_written_bag_reads_back(tmp_path, log, storage):
    path = tmp_path / f'run_{storage}'
    write_sim_bag(path, log, storage)
    assert not list(tmp_path.glob('*.partial-*'))
    meta = (path / 'metadata.yaml').read_text()
    assert 'version: 9' in meta and f'storage_identifier: {storage}' in meta
    ts = contract.typestore()
    with AnyReader([path], default_typestore=ts) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(conns) == set(contract.SIM_BAG)
        for name, conn in conns.items():
            assert conn.msgtype == contract.SIM_BAG[name].msgtype
        assert {c.topic: c.msgcount for c in reader.connections} == expected_counts(log)
        qos_inertia = conns['/plant/true_inertia'].ext.offered_qos_profiles[0]
        assert qos_inertia.durability == QosDurability.TRANSIENT_LOCAL
        qos_clock = conns['/clock'].ext.offered_qos_profiles[0]
        assert qos_clock.reliability == QosReliability.BEST_EFFORT and qos_clock.depth == 1
        stamps: dict[str, list[int]] = {}
        last = -1
        for conn, t_ns, raw in reader.messages():
            assert t_ns >= last  # time order
            last = t_ns
            stamps.setdefault(conn.topic, []).append(t_ns)
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/clock':
                assert msg.clock.sec * 10**9 + msg.clock.nanosec == t_ns
            elif conn.topic in ('/tf', '/tf_static'):  # every transform stamped at the bag time
                assert {t.header.stamp.sec * 10**9 + t.header.stamp.nanosec for t in msg.transforms} == {t_ns}
            elif conn.topic not in ('/wheel_voltage', '/estimator/payload_mass', '/robot_description'):
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns, conn.topic
            k = round(t_ns / 1e6)
            if conn.topic == '/joint_states' and k in (0, 777):
                assert list(msg.name) == ['left_wheel_joint', 'right_wheel_joint']
                np.testing.assert_array_equal(msg.position, log.joint_pos_rad[k])
                np.testing.assert_array_equal(msg.velocity, log.joint_vel_rad_s[k])
                np.testing.assert_array_equal(msg.effort, log.joint_effort_nm[k])
            if conn.topic == '/ground_truth' and k == 600:
                x, y, yaw, v, w = log.true_state[k]
                p = msg.pose.pose
                assert (p.position.x, p.position.y, msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (x, y, v, w)
                assert np.isclose(2 * np.arctan2(p.orientation.z, p.orientation.w), yaw)
                assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
            if conn.topic == '/wheel_voltage' and k == 97:
                np.testing.assert_array_equal(msg.data, log.voltage_v[k])
                assert (msg.layout.dim[0].label, msg.layout.dim[0].size, msg.layout.dim[0].stride) == ('wheel', 2, 2)
            if conn.topic == '/estimator/inertia' and k == 100:
                row = 4  # estimate times 0.02, 0.04, ... s
                assert msg.inertia.m == log.estimates.mass_kg[row]
                assert msg.inertia.com.x == -log.estimates.d_m[row]
                assert msg.inertia.izz == log.estimates.inertia_kg_m2[row]
            if conn.topic == '/plant/true_inertia' and k == 300:
                assert msg.inertia.m == log.true_inertia[1].mass_kg
            if conn.topic == '/diagnostics':
                status = msg.status[0]
                assert (status.name, status.hardware_id) == ('/estimator', 'evarobot')
                values = {kv.key: kv.value for kv in status.values}
                row = int(np.argmin(np.abs(log.estimates.time_s - t_ns / 1e9)))
                assert float(values['payload_kg']) == pytest.approx(log.estimates.payload_kg[row], rel=1e-8)
                assert values['mode'] == 'robust'
                assert status.level == (1 if log.estimates.excitation[row] < 1 else 0)
        assert stamps['/joint_states'] == list(range(0, 1_200_000_001, 1_000_000))
        assert stamps['/odom'] == list(range(0, 1_200_000_001, 20_000_000))


RCLPY_TYPES = {
    'rosgraph_msgs/msg/Clock': 'rosgraph_msgs.msg.Clock',
    'geometry_msgs/msg/TwistStamped': 'geometry_msgs.msg.TwistStamped',
    'sensor_msgs/msg/JointState': 'sensor_msgs.msg.JointState',
    'nav_msgs/msg/Odometry': 'nav_msgs.msg.Odometry',
    'std_msgs/msg/Float64MultiArray': 'std_msgs.msg.Float64MultiArray',
    'geometry_msgs/msg/PoseStamped': 'geometry_msgs.msg.PoseStamped',
    'geometry_msgs/msg/InertiaStamped': 'geometry_msgs.msg.InertiaStamped',
    'std_msgs/msg/Float64': 'std_msgs.msg.Float64',
    'diagnostic_msgs/msg/DiagnosticArray': 'diagnostic_msgs.msg.DiagnosticArray',
    'std_msgs/msg/String': 'std_msgs.msg.String',
}
# tf2_msgs is not among the PyPI ROS packages: /tf is checked with the official mcap-ros2 reader (test_view.py).
NO_RCLPY = ('/tf', '/tf_static')


def assert_same(ours: object, theirs: object, where: str) -> None:
    """Every field of a rosbags message equals the rclpy message's field, recursively."""
    fields = [f for f in getattr(ours, '__dataclass_fields__', {}) if not f.isupper() and f != '__msgtype__']
    if not fields:
        if isinstance(ours, (np.ndarray, list, tuple)):
            assert len(ours) == len(theirs), where
            for i, (a, b) in enumerate(zip(ours, theirs)):
                assert_same(a, b, f'{where}[{i}]')
        else:
            if isinstance(theirs, bytes) and len(theirs) == 1:  # rclpy spells `byte` as bytes
                theirs = theirs[0]
            assert ours == theirs, f'{where}: {ours!r} != {theirs!r}'
        return
    for name in fields:
        assert_same(getattr(ours, name), getattr(theirs, name), f'{where}.{name}')


def test_rclpy_decodes_every_topic(tmp_path, log):
    from rclpy.serialization import deserialize_message
    path = tmp_path / 'bag'
    write_sim_bag(path, log)
    seen = set()
    with AnyReader([path], default_typestore=contract.typestore()) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in seen or conn.topic in NO_RCLPY:
                continue
            seen.add(conn.topic)
            module, cls = RCLPY_TYPES[conn.msgtype].rsplit('.', 1)
            theirs = deserialize_message(bytes(raw), getattr(importlib.import_module(module), cls))
            assert_same(reader.deserialize(raw, conn.msgtype), theirs, conn.topic)
    assert seen == set(contract.SIM_BAG) - set(NO_RCLPY)


def test_refuses_existing_path(tmp_path, log):
    path = tmp_path / 'taken'
    path.mkdir()
    with pytest.raises(BagError, match='taken'):
        write_sim_bag(path, log)


def test_failure_inside_writer_leaves_nothing(tmp_path):
    path = tmp_path / 'bag'
    with pytest.raises(RuntimeError):
        with atomic_bag(path) as writer:
            conn = writer.add_connection('/x', 'std_msgs/msg/Float64', typestore=contract.typestore())
            writer.write(conn, 1, b'\x00\x01\x00\x00' + bytes(8))
            raise RuntimeError('boom')
    assert list(tmp_path.iterdir()) == []


def test_unknown_storage(tmp_path, log):
    with pytest.raises(BagError, match='storage'):
        write_sim_bag(tmp_path / 'bag', log, 'rosbag1')


CHILD = """
import sys
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.sim.output.write import write_sim_bag
log = synthetic_log(120.0)
print('writing', flush=True)
write_sim_bag(sys.argv[1], log, sys.argv[2])
print('done', flush=True)
"""


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigint_mid_write_leaves_a_complete_bag_or_none(tmp_path, storage):
    path = tmp_path / 'big'
    proc = subprocess.Popen([PY, '-c', CHILD, str(path), storage], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'writing'
    if not wait_for_partial(tmp_path, 'big', 1_000_000, proc, 60):
        proc.kill()
        pytest.fail(f'writer never started: {sorted(str(p) for p in tmp_path.rglob("*"))} {proc.communicate()}')
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and 'KeyboardInterrupt' in err
    assert [p.name for p in tmp_path.iterdir()] in ([], ['big'])
    if path.exists():  # only if the interrupt came after the rename
        with AnyReader([path], default_typestore=contract.typestore()) as reader:
            assert {c.topic: c.msgcount for c in reader.connections}['/joint_states'] == 120_001
