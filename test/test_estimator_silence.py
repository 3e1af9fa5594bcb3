"""The estimator says when joint_states stop while cmd_vel still comes: its input is cut off (the plant gone,
or a transport that dropped this reader), which DDS does not report and the estimator's diagnostics,
published per sample, cannot show."""

from __future__ import annotations

from dds_domains import free_domain

import pytest

from test_nodes_harness import Nodes, Probe, estimator_fed_by_probe, steady_wheels

pytest.importorskip('rclpy')

from geometry_msgs.msg import TwistStamped  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402

PERIOD_NS = 10_000_000  # joint_states every 10 ms, stamped as they are sent
LINE = 'no joint_states for'


def test_joint_states_that_stop_while_cmd_vel_comes_are_said_once(tmp_path) -> None:
    """1.5 s of both, 4 s of cmd_vel alone, 2.5 s of both, 3 s of neither (a run's end): one logged error
    at the silence, `joint_states_silences` 1 in the diagnostics after it, and nothing at the end."""
    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    try:
        diags, js_pub, cmd_pub = estimator_fed_by_probe(
            nodes, probe, {'joint_states.rate_hz': 100.0, 'joint_states_silence_s': 2.0})
        t_ns = [1_000_000_000]

        def send(seconds: float, joint_states: bool) -> None:
            for _ in range(int(seconds * 1e9 / PERIOD_NS)):
                t_ns[0] += PERIOD_NS
                cmd = TwistStamped()
                messages.set_stamp(cmd.header.stamp, t_ns[0])
                cmd.twist.linear.x = 0.2
                cmd_pub.publish(cmd)
                if joint_states:
                    js_pub.publish(steady_wheels(t_ns[0]))
                probe.spin_until(lambda: False, PERIOD_NS * 1e-9)

        send(1.5, joint_states=True)
        assert probe.spin_until(lambda: bool(diags), 10), nodes.log('estimator_node')
        assert diags[-1]['joint_states_silences'] == '0', diags[-1]
        assert LINE not in nodes.log('estimator_node')
        send(4.0, joint_states=False)
        probe.spin_until(lambda: False, 1.5)  # the check runs once a second
        log = nodes.log('estimator_node')
        assert log.count(LINE) == 1 and 'while cmd_vel still comes' in log, log
        count = len(diags)
        send(2.5, joint_states=True)
        assert probe.spin_until(lambda: len(diags) > count, 10), nodes.log('estimator_node')
        assert diags[-1]['joint_states_silences'] == '1', diags[-1]
        probe.spin_until(lambda: False, 3.0)  # neither comes: a run's end, not a silence
        assert nodes.log('estimator_node').count(LINE) == 1, nodes.log('estimator_node')
    finally:
        nodes.stop()
        probe.close()
