"""The fast path of the every-step topics (nodes/wire.py) is byte-compatible with rclpy's own (de)serialization."""

from __future__ import annotations

import math

import pytest

pytest.importorskip('rclpy')

from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from evarobot_lowlevel.nodes import messages, wire  # noqa: E402

NAMES = messages.JOINT_NAMES


def _js(frame: str = '', names=NAMES, n: int = 2) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_000_000
    msg.header.frame_id = frame
    msg.name = list(names)
    msg.position = [0.5, -1.5][:n]
    msg.velocity = [2.25, 3.5][:n]
    msg.effort = [-0.125, 0.75][:n]
    return msg


def test_joint_state_encoder_is_what_rclpy_reads() -> None:
    raw = wire.joint_state_encoder(NAMES).encode(12, 345_000_000, 0.5, -1.5, 2.25, 3.5, -0.125, 0.75)
    assert deserialize_message(raw, JointState) == _js()


def test_joint_state_decoder_fast_path_and_fallback() -> None:
    dec = wire.joint_state_decoder(NAMES)
    # rclpy's serializer leaves padding bytes undefined: the fast path must not depend on them.
    assert dec.decode(serialize_message(_js())) == (12, 345_000_000, 2.25, 3.5, -0.125, 0.75)
    assert dec.fallbacks == 0
    # Another frame id, other joint names: same values through rclpy's deserializer.
    assert dec.decode(serialize_message(_js(frame='base'))) == (12, 345_000_000, 2.25, 3.5, -0.125, 0.75)
    assert dec.decode(serialize_message(_js(names=['a', 'b']))) == (12, 345_000_000, 2.25, 3.5, -0.125, 0.75)
    assert dec.fallbacks == 2
    # Same size, other sequence lengths (3 positions, 1 velocity): the constant counts differ, so it is
    # not read at the fixed offsets; one velocity is not usable.
    msg = _js()
    msg.position, msg.velocity = [1.0, 2.0, 3.0], [4.0]
    assert len(serialize_message(msg)) == len(serialize_message(_js()))
    assert dec.decode(serialize_message(msg)) is None
    # No efforts: NaN; no velocities: rejected.
    msg = _js()
    msg.effort = []
    sample = dec.decode(serialize_message(msg))
    assert sample[:4] == (12, 345_000_000, 2.25, 3.5) and math.isnan(sample[4])
    assert dec.decode(serialize_message(_js(n=0))) is None


def test_twist_stamped_round_trip() -> None:
    raw = wire.twist_stamped_encoder(messages.BASE_FRAME).encode(3, 4, 0.5, 0.0, 0.0, 0.0, 0.0, -0.25)
    msg = deserialize_message(raw, TwistStamped)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 4, messages.BASE_FRAME)
    assert (msg.twist.linear.x, msg.twist.angular.z) == (0.5, -0.25)
    dec = wire.twist_stamped_decoder(messages.BASE_FRAME)
    assert dec.decode(serialize_message(msg)) == (3, 4, 0.5, -0.25) and dec.fallbacks == 0
    other = TwistStamped()
    other.twist.linear.x = 1.0
    assert dec.decode(serialize_message(other)) == (0, 0, 1.0, 0.0) and dec.fallbacks == 1


def test_voltage_cmd_round_trip() -> None:
    enc = wire.multi_array_encoder(messages.VOLTAGE_CMD_LABEL, 4)
    expected = messages.voltage_cmd_message(Float64MultiArray, MultiArrayDimension, 1.5, -2.5, 7_000_000_008)
    assert deserialize_message(enc.encode(1.5, -2.5, 7.0, 8.0), Float64MultiArray) == expected
    dec = wire.multi_array_decoder(messages.VOLTAGE_CMD_LABEL, 4)
    assert messages.voltage_cmd_values(dec.decode(serialize_message(expected))) == (1.5, -2.5, 7_000_000_008)
    assert dec.fallbacks == 0
    # A bare [left, right] from another publisher: no stamp.
    assert messages.voltage_cmd_values(dec.decode(serialize_message(Float64MultiArray(data=[1.0, 2.0])))) == \
        (1.0, 2.0, None)
    volt = wire.multi_array_encoder('wheel', 2).encode(0.25, 0.5)
    msg = deserialize_message(volt, Float64MultiArray)
    assert list(msg.data) == [0.25, 0.5] and msg.layout.dim[0].label == 'wheel' and msg.layout.dim[0].size == 2


@pytest.mark.timeout(60)
def test_the_every_step_shortcuts_give_what_rclpy_gives() -> None:
    """The publisher count, the clock reader and the raw publish of the live step's fast paths agree with
    rclpy's public calls: counts as publishers come, the clock's nanoseconds, bytes a subscriber reads."""
    import os
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from dds_domains import free_domain
    from evarobot_lowlevel.nodes.guard import publisher_counter
    from evarobot_lowlevel.nodes.qos import STEP_QOS

    context = rclpy.Context()
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    rclpy.init(context=context, domain_id=free_domain())
    try:
        node = rclpy.create_node('shortcuts', namespace='/robot7', context=context)
        count = publisher_counter(node, 'wheel_voltage_cmd')
        assert count() == node.count_publishers('wheel_voltage_cmd') == 0
        pubs = [node.create_publisher(Float64MultiArray, 'wheel_voltage_cmd', STEP_QOS) for _ in range(2)]
        node.create_publisher(Float64MultiArray, '/wheel_voltage_cmd', STEP_QOS)  # another namespace's topic
        assert count() == node.count_publishers('wheel_voltage_cmd') == 2
        now_ns = messages.clock_ns_reader(node.get_clock())
        before = node.get_clock().now().nanoseconds
        mine = now_ns()
        assert before <= mine <= node.get_clock().now().nanoseconds
        got: list[bytes] = []
        node.create_subscription(Float64MultiArray, 'wheel_voltage_cmd', got.append, STEP_QOS, raw=True)
        encoder = wire.Encoder(wire.multi_array_layout(messages.VOLTAGE_CMD_LABEL, 4), [('data',)])
        raw = encoder.encode(1.5, -2.5, 3.0, 4.0)
        publish = wire.raw_publisher(pubs[0])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            publish(raw)
            executor.spin_once(timeout_sec=0.05)
        assert got and got[0] == raw
        assert list(deserialize_message(got[0], Float64MultiArray).data) == [1.5, -2.5, 3.0, 4.0]
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
