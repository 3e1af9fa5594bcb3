"""The live model check: the estimator node's /diagnostics WARN for a hot motor (R_a +25 %, effort on) in the
lockstep graph, OK for the nominal plant."""

from __future__ import annotations

from dds_domains import free_domain

import pytest

from test_nodes_harness import Nodes, Probe, start_estimating_graph

pytest.importorskip('rclpy')


def _last_estimator_status(tmp_path, plant: dict) -> tuple[int, str, dict[str, str]]:
    """Run the graph for 4 s of plant time; the estimator's first /diagnostics with the check's verdict (level,
    message, values)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from evarobot_lowlevel.interfaces import contract
    from evarobot_lowlevel.nodes.qos import SLOW_QOS

    tmp_path.mkdir()
    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    seen: list[tuple[int, str, dict[str, str]]] = []
    try:
        probe.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: seen.extend(
            (s.level[0] if isinstance(s.level, bytes) else int(s.level), s.message,
             {kv.key: kv.value for kv in s.values}) for s in m.status if s.name == contract.DIAGNOSTIC_NAME),
            SLOW_QOS)
        start_estimating_graph(nodes, probe, {'sim.duration_s': 4.0, 'use_sim_time': True, **plant})
        # After the check's MIN_ROWS samples with current and voltage. Under load the estimator gets some
        # joint_states without their /wheel_voltage (970 of 2000 in 2 s once): 4 s leave room for that.
        def verdict() -> bool:
            return bool(seen) and 'no verdict' not in seen[-1][2].get('model_mismatch', 'no verdict')

        assert probe.spin_until(verdict, 120), (seen[-1:], nodes.log('estimator_node') + nodes.log('plant_node'))
        return seen[-1]
    finally:
        nodes.stop()
        probe.close()


@pytest.mark.timeout(240)
def test_estimator_diagnostics_warn_of_a_hot_motor_and_not_of_the_nominal_one(tmp_path) -> None:
    """R_a +25 % (plant.motor.resistance_ohm), effort on: WARN naming the armature equation and R_a +25 %;
    the nominal plant: model_mismatch_flagged false and no mismatch in the message."""
    level, message, values = _last_estimator_status(tmp_path / 'hot', {'plant.motor.resistance_ohm': 0.776915})
    assert level == 1 and 'armature equation' in message and 'R_a left +25' in message, (level, message)
    assert values['model_mismatch_flagged'] == 'true', values
    level, message, values = _last_estimator_status(tmp_path / 'nominal', {})
    assert values['model_mismatch_flagged'] == 'false' and 'mismatch' not in message, (level, message, values)
    assert 'fits the model' in values['model_mismatch'], values
