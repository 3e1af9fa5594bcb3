"""read_bag: vectorised decoding equals the typestore, also for rclpy-serialized and big-endian messages."""

from __future__ import annotations

from dds_domains import free_domain

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(free_domain(keep=True))

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.bag.writer import atomic_bag
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.errors import BagError


def _yaw(q) -> float:
    return float(np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2)))


def reference_columns(path) -> dict[str, dict[str, list]]:
    """The same columns as read_bag, built message by message with the typestore."""
    out: dict[str, dict[str, list]] = {}
    with AnyReader([path], default_typestore=contract.typestore()) as reader:
        for conn, t_ns, raw in reader.messages():
            m = reader.deserialize(raw, conn.msgtype)
            row: dict[str, object] = {'t_ns': t_ns}
            if conn.msgtype == 'sensor_msgs/msg/JointState':
                row.update(position=list(m.position), velocity=list(m.velocity), effort=list(m.effort))
            elif conn.msgtype == 'nav_msgs/msg/Odometry':
                p = m.pose.pose
                row.update(x=p.position.x, y=p.position.y, yaw=_yaw(p.orientation), v=m.twist.twist.linear.x,
                           w=m.twist.twist.angular.z)
            elif conn.msgtype == 'geometry_msgs/msg/TwistStamped':
                row.update(v=m.twist.linear.x, w=m.twist.angular.z)
            elif conn.msgtype == 'std_msgs/msg/Float64MultiArray':
                row.update(data=list(m.data))
            elif conn.msgtype == 'geometry_msgs/msg/InertiaStamped':
                row.update(m=m.inertia.m, com_x=m.inertia.com.x, izz=m.inertia.izz)
            elif conn.msgtype == 'std_msgs/msg/Float64':
                row.update(data=m.data)
            elif conn.msgtype == 'geometry_msgs/msg/PoseStamped':
                row.update(x=m.pose.position.x, y=m.pose.position.y, yaw=_yaw(m.pose.orientation))
            elif conn.msgtype == 'rosgraph_msgs/msg/Clock':
                row.update(clock_ns=m.clock.sec * 10**9 + m.clock.nanosec)
            for key, value in row.items():
                out.setdefault(conn.topic, {}).setdefault(key, []).append(value)
    return out


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_read_bag_equals_typestore(tmp_path, storage):
    log = synthetic_log(0.8, payload_at_s=0.4, seed=5)
    path = tmp_path / 'bag'
    write_sim_bag(path, log, storage)
    bag = read_bag(path)
    ref = {topic: cols for topic, cols in reference_columns(path).items() if topic in contract.BY_NAME}
    assert set(bag.topics) == set(contract.BY_NAME) and not bag.missing()
    assert bag.storage == storage
    for topic, cols in ref.items():
        data = bag.topics[topic]
        np.testing.assert_array_equal(data.t_ns, cols.pop('t_ns'))
        for key, values in cols.items():
            np.testing.assert_array_equal(data.cols[key], np.array(values), err_msg=f'{topic} {key}')
    np.testing.assert_array_equal(bag.topics['/joint_states'].cols['velocity'], log.joint_vel_rad_s)
    diag = bag.topics['/diagnostics']
    assert diag.count == 1  # estimates from 0.02 s to 0.8 s: one report at 0.02 s
    np.testing.assert_allclose(diag.cols['payload_kg'], log.estimates.payload_kg[:1], rtol=1e-8)


def test_rclpy_and_big_endian_messages_decode(tmp_path):
    """rclpy leaves garbage in padding; frame ids change mid-bag; some messages are big-endian CDR."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from nav_msgs.msg import Odometry
    ts = contract.typestore()
    rng = np.random.default_rng(2)
    n = 300
    pos, vel, eff = rng.standard_normal((3, n, 2))
    xs = rng.standard_normal(n)
    path = tmp_path / 'mixed'
    with atomic_bag(path) as writer:
        js = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState', typestore=ts)
        od = writer.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=ts)
        for i in range(n):
            m = JointState()
            m.header.stamp.sec, m.header.stamp.nanosec = i, 7
            m.header.frame_id = 'abc' if i < 100 else 'base'
            m.name = ['l', 'r']
            m.position, m.velocity, m.effort = pos[i].tolist(), vel[i].tolist(), eff[i].tolist()
            raw = serialize_message(m)
            if i % 50 == 7:  # big endian through the typestore
                raw = bytes(ts.serialize_cdr(ts.deserialize_cdr(raw, 'sensor_msgs/msg/JointState'),
                                             'sensor_msgs/msg/JointState', little_endian=False))
                assert raw[:2] == b'\x00\x00'
            writer.write(js, i * 1000, raw)
            o = Odometry()
            o.header.frame_id = 'odom' if i % 2 else 'map'
            o.pose.pose.position.x = float(xs[i])
            o.pose.pose.orientation.w = 1.0
            writer.write(od, i * 1000 + 1, serialize_message(o))
    bag = read_bag(path)
    js_cols = bag.topics['/joint_states'].cols
    np.testing.assert_array_equal(js_cols['position'], pos)
    np.testing.assert_array_equal(js_cols['velocity'], vel)
    np.testing.assert_array_equal(js_cols['effort'], eff)
    np.testing.assert_array_equal(js_cols['stamp_ns'], np.arange(n) * 10**9 + 7)
    np.testing.assert_array_equal(bag.topics['/odom'].cols['x'], xs)
    assert bag.missing() and '/joint_states' not in bag.missing()


def test_wrong_type_on_contract_topic(tmp_path):
    path = tmp_path / 'wrong'
    with atomic_bag(path) as writer:
        conn = writer.add_connection('/joint_states', 'std_msgs/msg/Float64', typestore=contract.typestore())
        writer.write(conn, 1, b'\x00\x01\x00\x00' + bytes(8))
    with pytest.raises(BagError, match=r'wrong.*/joint_states has type std_msgs/msg/Float64, expected sensor_msgs'):
        read_bag(path)


def test_garbage_payload_is_a_bag_error(tmp_path):
    path = tmp_path / 'garbage'
    with atomic_bag(path) as writer:
        conn = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState', typestore=contract.typestore())
        writer.write(conn, 1, b'\x00\x01\x00\x00\xff\xff')
    with pytest.raises(BagError, match='garbage.*/joint_states'):
        read_bag(path)
