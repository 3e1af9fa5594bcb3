"""Lockstep survives a lost command: the plant waits lockstep_timeout_s, then steps with the held command."""

from __future__ import annotations

from dds_domains import free_domain

import time
from pathlib import Path

import pytest

from test_nodes_harness import Nodes, Probe

pytest.importorskip('rclpy')

from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402
from evarobot_lowlevel.nodes.qos import STEP_QOS  # noqa: E402

DROP = 50  # the step whose command the probe never sends


def test_lost_command_is_held_and_lockstep_goes_on(tmp_path: Path) -> None:
    """The probe plays the controller and drops the answer to step DROP: the plant holds the previous
    command once (one timeout), and every other step is taken on its own command (no more timeouts)."""
    nodes, probe = Nodes(domain := free_domain(), tmp_path), Probe(domain)
    try:
        stamps: list[int] = []
        waited: dict[int, float] = {}
        pub = probe.node.create_publisher(Float64MultiArray, 'wheel_voltage_cmd', STEP_QOS)
        last = [time.monotonic()]

        def on_js(msg: JointState) -> None:
            t_ns = messages.ns_of(msg.header.stamp)
            now = time.monotonic()
            waited[len(stamps)] = now - last[0]
            last[0] = now
            stamps.append(t_ns)
            if len(stamps) - 1 != DROP:
                pub.publish(messages.voltage_cmd_message(Float64MultiArray, MultiArrayDimension, 1.0, 1.0, t_ns))

        probe.node.create_subscription(JointState, 'joint_states', on_js, STEP_QOS)
        nodes.start('plant_node', {'sim.duration_s': 0.2, 'use_sim_time': True, 'lockstep_timeout_s': 0.5,
                                   'command_timeout_s': 0.1, 'wait_for_subscribers': 1,
                                   'command_publisher': 'probe'})  # the probe plays the controller
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1 and len(stamps) >= 201, 40), \
            (len(stamps), nodes.log('plant_node'))
        period = 1_000_000
        assert stamps == [k * period for k in range(201)]  # every step, in order, none repeated
        # Step DROP+1 came only after the lockstep timeout (0.5 s); the others at once.
        assert waited[DROP + 1] >= 0.45, waited[DROP + 1]
        assert max(w for k, w in waited.items() if k not in (0, DROP + 1)) < 0.4
        probe.spin_until(lambda: 'stepping with the held command' in nodes.log('plant_node'), 5)
        log = nodes.log('plant_node')
        assert log.count('stepping with the held command') == 1, log
        assert '0 V' not in log  # a held command, not the 0 V of command_timeout_s
    finally:
        nodes.stop()
        probe.close()
