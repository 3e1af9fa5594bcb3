"""The live graph follows a payload schedule set through the plant's parameter service (issue 8)."""

from __future__ import annotations

from pathlib import Path

import pytest
from dds_domains import free_domain

from test_nodes_harness import Nodes, Probe, start_estimating_graph, watch_diagnostics

pytest.importorskip('rclpy')


def test_estimator_node_follows_a_scheduled_payload_change(tmp_path: Path) -> None:
    """payload.changes set at run time: the plant changes at that step, publishes the truth, the estimate follows."""
    from rcl_interfaces.srv import GetParameters, SetParameters
    from rclpy.parameter import Parameter

    from diagnostic_msgs.msg import DiagnosticArray

    from evarobot_lowlevel.nodes.qos import SLOW_QOS

    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    try:
        params = {'sim.duration_s': 32.0, 'use_sim_time': True, 'payload.mass_kg': 2.0}
        # The plant waits up to 2 s for each command: in two CI runs, one or two lockstep timeouts (a step with
        # the held command, 50 ms by default) came before a change that the estimate then did not follow.
        stamps, est, truth = start_estimating_graph(nodes, probe, params, plant={'lockstep_timeout_s': 2.0})
        diagnostics = watch_diagnostics(probe)
        diags: list[dict[str, str]] = []
        probe.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.extend(
            {kv.key: kv.value for kv in s.values} for s in m.status if s.name == '/estimator'),
            SLOW_QOS)
        assert probe.spin_until(lambda: stamps and stamps[-1] >= 16_000_000_000 and est and est[0][0] < stamps[-1],
                                600), nodes.log('plant_node')
        change_s = round(stamps[-1] / 1e9) + 3.0  # a few seconds ahead of the plant
        change_ns = int(change_s * 1e9)
        client = probe.node.create_client(SetParameters, '/plant/set_parameters')
        assert probe.spin_until(lambda: client.service_is_ready(), 10)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter('payload.changes', value=f'{change_s}:8').to_parameter_msg()]))
        assert probe.spin_until(future.done, 10) and future.result().results[0].successful
        assert probe.spin_until(lambda: stamps and stamps[-1] >= change_ns + 10_000_000_000, 600), \
            nodes.log('plant_node')
        # the truth is published at the change, stamped with the step it takes effect at
        assert (change_ns, pytest.approx(13.402 + 8.0)) in [(t, m) for t, m in truth], truth
        getter = probe.node.create_client(GetParameters, '/plant/get_parameters')
        assert probe.spin_until(lambda: getter.service_is_ready(), 10)
        got = getter.call_async(GetParameters.Request(names=['payload.mass_kg']))
        assert probe.spin_until(got.done, 10) and got.result().values[0].double_value == 8.0
        before = [m for t, m in est if change_ns - 2_000_000_000 <= t < change_ns]
        after = [m for t, m in est if change_ns + 8_000_000_000 <= t <= change_ns + 10_000_000_000]
        assert before and all(abs(m - 2.0) < 0.5 for m in before), before
        # offline, 95 of 100 such changes are within 0.5 kg by 10.5 s: 1 kg here, as the other live test
        course = [(round((t - change_ns) / 1e9, 2), round(m, 2)) for t, m in est if t >= change_ns - 1_000_000_000]
        assert after and all(abs(m - 8.0) < 1.0 for m in after), (f'change at {change_s} s; (s after it, kg) '
                                                                 f'every 0.5 s: {course[::25]}; diagnostics: {diagnostics}')
        assert min(m for t, m in est if t >= change_ns - 2_000_000_000) > 1.0  # never back to the prior
        # which hypothesis is published, and how far the drift check widened the interval
        assert len(diags) >= 10 and all(d['candidate'] in ('0', '1') for d in diags), diags[-1:]
        assert all(0.0 <= float(d[k]) < 1.0 for d in diags for k in ('mass_drift_share', 'inertia_drift_share'))
        assert int(diags[-1]['changes_detected']) >= 1
        # the estimate had all of its input
        assert diags[-1]['lost_joint_states'] == diags[-1]['joint_states_missing'] == '0', diags[-1]
    finally:
        nodes.stop()
        probe.close()
