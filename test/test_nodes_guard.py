"""The controller and the estimator trust one joint_states publisher: a forger's samples and repeated stamps
raise a diagnostics ERROR and are not answered."""

from __future__ import annotations

from dds_domains import free_domain

import pytest

from test_nodes_harness import Nodes, Probe

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402
from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS  # noqa: E402


def _js(t_ns: int, vel: float) -> JointState:
    msg = JointState()
    messages.set_stamp(msg.header.stamp, t_ns)
    msg.name = list(messages.JOINT_NAMES)
    msg.position = [0.0, 0.0]
    msg.velocity = [vel, vel]
    msg.effort = [0.0, 0.0]
    return msg


@pytest.mark.parametrize('node', ['controller_node', 'estimator_node'])
def test_second_publisher_and_repeated_stamps_are_an_error_and_ignored(tmp_path, node):
    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    try:
        nodes.start(node, {'sync_cmd_vel': False} if node == 'controller_node' else {})
        answered: list[int] = []
        statuses: list[DiagnosticStatus] = []  # the guard's, every level
        probe.node.create_subscription(Float64MultiArray, 'wheel_voltage_cmd',
                                       lambda m: answered.append(int(m.data[2]) * 10**9 + int(m.data[3])),
                                       STEP_QOS)
        probe.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: statuses.extend(s for s in m.status if 'guard' in s.name),
            SLOW_QOS)

        def errors() -> list[DiagnosticStatus]:
            return [s for s in statuses if s.level == DiagnosticStatus.ERROR]

        def stale(status: DiagnosticStatus) -> int:
            return int({kv.key: kv.value for kv in status.values}['non_increasing_stamps'])

        plant = probe.node.create_publisher(JointState, 'joint_states', STEP_QOS)
        assert probe.spin_until(lambda: plant.get_subscription_count() >= 1, 20), nodes.log(node)
        for k in range(1, 6):
            plant.publish(_js(k * 1_000_000, 1.0))
            probe.spin_until(lambda: False, 0.05)
        forger_node = probe.rclpy.create_node('forger', context=probe.context)
        forger = forger_node.create_publisher(JointState, 'joint_states', STEP_QOS)
        assert probe.spin_until(lambda: forger.get_subscription_count() >= 1, 20), nodes.log(node)
        probe.spin_until(lambda: False, 0.5)
        for k in range(6, 11):
            forger.publish(_js(k * 1_000_000 + 500_000, 50.0))  # while two nodes publish, nothing is used
            plant.publish(_js(k * 1_000_000, 1.0))
            probe.spin_until(lambda: False, 0.05)
        assert probe.spin_until(lambda: bool(errors()), 10), nodes.log(node)
        text = errors()[-1].message
        assert 'second publisher' in text and '(ignored)' in text, text
        forger_node.destroy_node()
        # The node has seen the forger go once its guard clears (an OK status after the ERROR).
        seen = len(statuses)
        assert probe.spin_until(lambda: any(s.level == DiagnosticStatus.OK for s in statuses[seen:]), 10), [
            s.message for s in statuses[seen:]]
        seen = len(statuses)
        for k in (11, 12, 12, 11, 13):  # repeated and older stamps are not used
            plant.publish(_js(k * 1_000_000, 1.0))
            probe.spin_until(lambda: False, 0.05)
        # said at the first one (an ERROR at once), and counted in the statuses after it (ERROR or OK)
        assert probe.spin_until(lambda: any(s.level == DiagnosticStatus.ERROR for s in statuses[seen:])
                                and any(stale(s) >= 2 for s in statuses[seen:]), 10), [
            (s.level, s.message) for s in statuses[seen:]]
        values = {kv.key: kv.value for kv in statuses[-1].values}
        assert int(values['foreign_samples']) >= 9, values
        if node == 'controller_node':
            probe.spin_until(lambda: len(answered) >= 8, 5)
            probe.spin_until(lambda: False, 0.3)
            assert answered == [k * 1_000_000 for k in (1, 2, 3, 4, 5, 11, 12, 13)], answered
    finally:
        nodes.stop()
        probe.close()


_GID_PROBE = '''
import sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental.events_executor import EventsExecutor
from sensor_msgs.msg import JointState
rclpy.init()
nodes = [rclpy.create_node(n) for n in ('gid_plant', 'gid_forger', 'gid_reader')]
infos = []
nodes[2].create_subscription(JointState, 'joint_states', lambda msg, info: infos.append(info), 100)
pubs = [n.create_publisher(JointState, 'joint_states', 100) for n in nodes[:2]]
ex = EventsExecutor() if sys.argv[1] == 'events' else SingleThreadedExecutor()
for n in nodes:
    ex.add_node(n)
try:
    end = time.monotonic() + 10
    while time.monotonic() < end and len({bytes(i['publisher_gid']['data']) for i in infos}) < 2:
        for p in pubs:
            p.publish(JointState())
        ex.spin_once(timeout_sec=0.02)
except Exception as err:
    print('failed:', type(err).__name__, err)
    sys.exit(0)
graph = {bytes(i.endpoint_gid[:16]): i.node_name for i in nodes[2].get_publishers_info_by_topic('/joint_states')}
print('senders:', sorted(graph.get(bytes(i['publisher_gid']['data'][:16]), '?') for i in {bytes(i['publisher_gid']['data']): i for i in infos}.values()))
'''


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_per_message_publisher_gids_by_executor(tmp_path, executor):
    """What keeps the guard from keeping the plant's samples while a forger publishes: the GIDs in a
    subscription's MessageInfo name each sender (SingleThreadedExecutor), but the EventsExecutor, the
    graph's default, fails on such a callback. When rclpy fixes that, this test fails: then use them."""
    import subprocess
    import sys

    from conftest import ROOT, ros_env

    done = subprocess.run([sys.executable, '-c', _GID_PROBE, executor], cwd=ROOT, env=ros_env(free_domain()),
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    if executor == 'events':
        assert 'failed: SystemError' in done.stdout, done.stdout
    else:
        assert "senders: ['gid_forger', 'gid_plant']" in done.stdout, done.stdout
