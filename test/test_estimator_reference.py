"""A joint_states sample whose cmd_vel never comes is left out and counted (`reference_late`), not paired with
an older cmd_vel: another stamp's reference gives the robust estimator wrong instruments, a hole does not."""

from __future__ import annotations

import time

from dds_domains import free_domain

import pytest

from test_nodes_harness import Nodes, Probe, estimator_fed_by_probe, steady_wheels

pytest.importorskip('rclpy')

from geometry_msgs.msg import TwistStamped  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402

pytestmark = pytest.mark.timeout(240)

PERIOD_NS = 10_000_000  # joint_states every 10 ms, stamped as they are sent
GAP_SAMPLES = 150  # joint_states sent while no cmd_vel comes


def test_samples_without_their_cmd_vel_are_left_out_and_counted(tmp_path) -> None:
    """2 s of both topics, 1.5 s of joint_states alone, a pause longer than reference_wait_s, 1.5 s of both:
    the 150 lone samples are counted in reference_late and do not reach the estimator (its sample count
    grows by the paired ones only)."""
    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    try:
        diags, js_pub, cmd_pub = estimator_fed_by_probe(
            nodes, probe, {'joint_states.rate_hz': 100.0, 'reference_wait_s': 0.5})
        # Stamps on the node's clock (wall time: the node is not on sim time), as a graph's are: a cmd_vel stamp
        # far from it would be timed by its arrival.
        t_ns = [time.time_ns()]

        def send(count: int, cmd_vel: bool) -> None:
            for i in range(count):
                t_ns[0] += PERIOD_NS
                if cmd_vel:
                    cmd = TwistStamped()
                    messages.set_stamp(cmd.header.stamp, t_ns[0])
                    cmd.twist.linear.x = 0.2 + 0.05 * (i % 50) / 50
                    cmd_pub.publish(cmd)
                js_pub.publish(steady_wheels(t_ns[0]))
                probe.spin_until(lambda: False, PERIOD_NS * 1e-9)

        send(200, cmd_vel=True)
        assert probe.spin_until(lambda: bool(diags), 10), nodes.log('estimator_node')
        assert diags[-1]['reference_late'] == '0', diags[-1]
        send(GAP_SAMPLES, cmd_vel=False)
        probe.spin_until(lambda: False, 2.0)  # free time past reference_wait_s: the lone samples are given up
        send(150, cmd_vel=True)
        # The last diagnostics (once a second of stamps) is at 4 s of the 4.5 s sent: 200 + 50 paired samples
        # before it (with the lone ones also used it would be 400).
        assert probe.spin_until(lambda: any(d['reference_late'] == str(GAP_SAMPLES) for d in diags), 10), [
            {k: d[k] for k in ('reference_late', 'samples', 'joint_states_missing', 'lost_joint_states',
                               'lost_cmd_vel') if k in d} for d in diags]
        final = next(d for d in diags if d['reference_late'] == str(GAP_SAMPLES))
        assert 200 <= int(final['samples']) < 300, final
    finally:
        nodes.stop()
        probe.close()
