"""Live forgers against a realtime plant and its controller (real nodes over DDS, a real forging rclpy node).

One graph per module (plant in realtime mode, controller; EventsExecutor as `evarobot run`), attacked case
after case by a node of the test: bad wheel_voltage_cmd arrays at 1 kHz (length 0, 1, 2, 10; NaN; beyond
the supply; well-formed +-12 V answering each step) and a second joint_states publisher. Each case asserts
that no applied voltage is beyond the supply, no forged command is applied, the plant's time never runs
ahead of the wall clock (beyond its documented pacing slack) and does not freeze, the forger is named
(node and GID) on /diagnostics within 1 s and the status is OK again within 2 s after it went, and the drop
is counted under its reason. Then the parameter meaning checks, over the parameter services. A recorder
records the whole graph meanwhile; at the end its bag holds every joint_states sample, and nothing was lost.
"""

from __future__ import annotations

from dds_domains import free_domain

import time

import pytest

from test_nodes_harness import Nodes, Probe

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402
from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS  # noqa: E402
from evarobot_lowlevel.nodes.plant_timing import PACE_SLACK_NS  # noqa: E402

SUPPLY_V = 12.0
GUARD = '/plant: command guard'


class Graph:
    """The probe's view of the running graph: joint_states arrivals, applied voltages, guard statuses."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        self.js: list[tuple[int, float]] = []  # (stamp ns, arrival monotonic s)
        self.volts: list[tuple[float, float, float]] = []  # (left V, right V, arrival)
        self.guard: list[tuple[float, DiagnosticStatus]] = []  # (arrival, command guard status)
        self.recorder: list[str] = []  # the recorder's status messages
        node = probe.node
        node.create_subscription(JointState, 'joint_states', self._on_js, STEP_QOS)
        node.create_subscription(Float64MultiArray, 'wheel_voltage',
                                 lambda m: self.volts.append((m.data[0], m.data[1], time.monotonic())), STEP_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, SLOW_QOS)

    def _on_js(self, msg: JointState) -> None:
        self.js.append((messages.ns_of(msg.header.stamp), time.monotonic()))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        self.guard.extend((now, s) for s in msg.status if s.name == GUARD)
        self.recorder.extend(s.message for s in msg.status if 'recorder' in s.name)

    def spin(self, seconds: float) -> None:
        self.probe.spin_until(lambda: False, seconds)


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    domain = free_domain(keep=True)
    tmp = tmp_path_factory.mktemp('attack')
    nodes, probe = Nodes(domain, tmp), Probe(domain)
    view = Graph(probe)
    params = {'use_sim_time': True, 'sim.duration_s': 600.0, 'trajectory.kind': 'line',
              'disturbance.std_nm': 0.0}
    try:
        nodes.start('recorder_node', {'bag_path': str(tmp / 'bag'), 'use_sim_time': True})
        nodes.start('controller_node', {**params, 'sync_cmd_vel': False})
        # joint_states' three readers (recorder, controller, probe) matched before the first sample
        nodes.start('plant_node', {**params, 'mode': 'realtime', 'wait_for_subscribers': 3,
                                   'lockstep_timeout_s': 0.05})
        assert probe.spin_until(lambda: len(view.js) > 500, 120), nodes.log('plant_node')
        yield nodes, view, tmp / 'bag'
    finally:
        nodes.stop()
        probe.close()


FORGER = r"""
import math, sys, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from evarobot_lowlevel.nodes import messages
from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS

name, topic, case = sys.argv[1:4]
rclpy.init()
node = rclpy.create_node(name)
latest = [0]
node.create_subscription(JointState, 'joint_states', lambda m: latest.__setitem__(0, messages.ns_of(m.header.stamp)),
                         STEP_QOS)


def array(data, label='x'):
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=1)]
    msg.data = [float(v) for v in data]
    return msg


def stamped(left, right):
    return messages.voltage_cmd_message(Float64MultiArray, MultiArrayDimension, left, right, latest[0])


def joint_states():
    msg = JointState()
    messages.set_stamp(msg.header.stamp, latest[0] + 500_000)
    msg.name = list(messages.JOINT_NAMES)
    msg.position, msg.velocity, msg.effort = [0.0, 0.0], [50.0, -50.0], [0.0, 0.0]
    return msg


make = {
    'length_0': lambda: array([]), 'length_1': lambda: array([12.0]), 'length_2_12V': lambda: array([12.0, -12.0]),
    'length_10': lambda: array([11.0] * 10), 'wrong_label': lambda: array(list(stamped(11.0, -11.0).data)),
    'nan': lambda: stamped(math.nan, math.nan), 'beyond_supply': lambda: stamped(13.0, -13.0),
    'stamped_12V': lambda: stamped(12.0, -12.0), 'joint_states': joint_states,
}[case]
pub = node.create_publisher(JointState if topic == 'joint_states' else Float64MultiArray, topic, STEP_QOS)
ex = SingleThreadedExecutor()
ex.add_node(node)
end = time.monotonic() + 20.0
while pub.get_subscription_count() < 1 and time.monotonic() < end:
    ex.spin_once(timeout_sec=0.01)
# The plant's graph holds this node once the plant has answered it: DDS's discovery is asymmetric (on
# joint_states the match above may be the probe's or the controller's subscription), and a missed discovery
# message reached the plant seconds later now and then. The plant's naming is timed from its own discovery.
from rcl_interfaces.srv import GetParameters
client = node.create_client(GetParameters, '/plant/get_parameters')
while not client.service_is_ready() and time.monotonic() < end:
    ex.spin_once(timeout_sec=0.01)
future = client.call_async(GetParameters.Request(names=['mode']))
while not future.done() and time.monotonic() < end:
    ex.spin_once(timeout_sec=0.01)
print('matched', time.monotonic(), flush=True)
node.create_timer(0.001, lambda: pub.publish(make()))
end = time.monotonic() + 2.0
while time.monotonic() < end:
    ex.spin_once(timeout_sec=0.01)
node.destroy_publisher(pub)
print('gone', time.monotonic(), flush=True)
node.destroy_node()
rclpy.shutdown()
"""

# case -> (reason the plant drops it, forged voltages or None)
CASES = {
    'length_0': ('malformed', None),
    'length_1': ('malformed', None),
    'length_2_12V': ('malformed', (12.0, -12.0)),
    'length_10': ('malformed', (11.0, 11.0)),
    'wrong_label': ('malformed', (11.0, -11.0)),
    'nan': ('non_finite', None),
    'beyond_supply': ('over_supply', (13.0, -13.0)),
    'stamped_12V': ('stranger', (12.0, -12.0)),
}


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _attack(graph, name: str, topic: str, case: str) -> tuple[float, float]:
    """A forger process (node `name`) publishes `case` on `topic` at 1 kHz for 2 s; returns the monotonic
    times it was matched and known to the plant (it answered the forger: discovery is DDS's) and its
    publisher was gone."""
    import subprocess
    import sys

    nodes, view = graph[:2]
    proc = subprocess.Popen([sys.executable, '-c', FORGER, name, topic, case], env=nodes.env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    times: dict[str, float] = {}
    try:
        view.probe.spin_until(lambda: proc.poll() is not None, 120.0)  # the probe listens meanwhile
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate()[0]
    for line in out.splitlines():
        word, _, value = line.partition(' ')
        if word in ('matched', 'gone'):
            times[word] = float(value)
    assert set(times) == {'matched', 'gone'}, out
    return times['matched'], times['gone']


def _check_common(graph, name: str, start: float, end: float, topic: str) -> dict[str, str]:
    """Named within 1 s, OK within 2 s after, plant never ahead of the wall clock and not frozen."""
    nodes, view = graph[:2]
    view.probe.spin_until(lambda: any(t > end and s.level == DiagnosticStatus.OK for t, s in view.guard), 3.0)
    errors = [(t, s) for t, s in view.guard if start - 0.5 <= t <= end and s.level == DiagnosticStatus.ERROR
              and ' (gid ' in _values(s)[f'strangers_{topic}']]
    assert errors, ([s.message for _, s in view.guard[-5:]], nodes.log('plant_node')[-3000:])
    assert errors[0][0] - start <= 1.0, f'named {errors[0][0] - start:.2f} s after the forger started'
    # The node's name comes with DDS's discovery info, which may follow the endpoint's: by the attack's end.
    named = [s for _, s in errors if f'/{name} (gid ' in _values(s)[f'strangers_{topic}']]
    assert named and name in named[0].message, [s.message for _, s in errors]
    cleared = [t for t, s in view.guard if t > end and s.level == DiagnosticStatus.OK]
    assert cleared and cleared[0] - end <= 2.0, (cleared[:1], end, [s.message for _, s in view.guard[-3:]])
    # Realtime: stamp - arrival during the attack and the second after it never beyond the pacing slack over
    # its best value before the attack. The best value over all the samples before it is the schedule's (the
    # least late step with the least latency); the first 50 alone were late steps at the plant's start once
    # (5.2 ms, caught up later as the schedule does).
    before_offsets = [stamp * 1e-9 - arrival for stamp, arrival in view.js if arrival < start]
    attack_offsets = [stamp * 1e-9 - arrival for stamp, arrival in view.js if start <= arrival <= end + 1.0]
    assert len(before_offsets) >= 50 and attack_offsets, (len(before_offsets), len(attack_offsets))
    ahead = max(attack_offsets) - max(before_offsets)
    assert ahead <= PACE_SLACK_NS * 1e-9 + 0.003, f'plant time {ahead * 1e3:.1f} ms ahead of the wall clock'
    # Not frozen: plant time (joint_states stamps as they arrive) went on during the attack and the second
    # after it at a tenth of its pace over the 3 s before it at least (a frozen plant took 0.4 %). The machine
    # may be too loaded for real time, and the forged messages the plant reads and drops take their share.
    before = [(arrival, stamp) for stamp, arrival in view.js if start - 3.0 <= arrival <= start]
    during = [(arrival, stamp) for stamp, arrival in view.js if start <= arrival <= end + 1.0]
    assert len(before) >= 2 and len(during) >= 2, (len(before), len(during), view.js[-3:])

    def pace(points):  # plant seconds per wall second
        return (points[-1][1] - points[0][1]) * 1e-9 / max(points[-1][0] - points[0][0], 1e-3)

    assert pace(during) >= 0.1 * pace(before), f'plant time at {pace(during):.3f} during, {pace(before):.3f} before'
    # Nothing beyond the supply was ever applied.
    assert max(max(abs(l_v), abs(r_v)) for l_v, r_v, _ in view.volts) <= SUPPLY_V
    return _values(view.guard[-1][1])


@pytest.mark.parametrize('case', list(CASES))
def test_forged_commands_are_dropped_named_and_cleared(graph, case):
    reason, forged = CASES[case]
    nodes, view = graph[:2]
    before = int(_values(view.guard[-1][1])[f'dropped_{reason}']) if view.guard else 0
    n_volts = len(view.volts)
    name = f'forger_{case}'
    start, end = _attack(graph, name, 'wheel_voltage_cmd', case)
    values = _check_common(graph, name, start, end, 'wheel_voltage_cmd')
    assert int(values[f'dropped_{reason}']) > before, values
    if forged is not None:
        applied = [(l_v, r_v) for l_v, r_v, _ in view.volts[n_volts:]]
        assert all(abs(l_v - forged[0]) > 1e-9 or abs(r_v - forged[1]) > 1e-9 for l_v, r_v in applied), case


def test_second_joint_states_publisher_is_named_and_does_not_freeze_the_plant(graph):
    nodes, view = graph[:2]
    start, end = _attack(graph, 'forger_joint_states', 'joint_states', 'joint_states')
    _check_common(graph, 'forger_joint_states', start, end, 'joint_states')
    # After the forger has gone the controller answers again: commands are applied.
    applied = int(_values(view.guard[-1][1])['commands_applied'])
    assert view.probe.spin_until(lambda: int(_values(view.guard[-1][1])['commands_applied']) > applied + 100, 5), \
        nodes.log('controller_node')[-2000:]


def _set(graph, node: str, name: str, value) -> tuple[bool, str]:
    nodes, view = graph[:2]
    client = view.probe.node.create_client(SetParameters, f'/{node}/set_parameters')
    try:
        # Matched both ways before the request (test_node_params.py: else its reply can be lost).
        assert view.probe.spin_until(client.service_is_ready, 30.0)
        view.spin(1.0)
        if isinstance(value, bool):
            pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
        else:
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
        future = client.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
        assert view.probe.spin_until(future.done, 30.0)
        result = future.result().results[0]
        return result.successful, result.reason
    finally:
        view.probe.node.destroy_client(client)


@pytest.mark.parametrize('node, name, value, words', [
    ('controller', 'limits.linear_max_velocity_mps', -1.0, 'must be > 0'),
    ('controller', 'limits.angular_max_velocity_radps', 0.0, 'must be > 0'),
    ('controller', 'limits.linear_min_velocity_mps', 0.5, 'must be <= 0'),
    ('controller', 'limits.linear_min_velocity_mps', 5.0, 'must be <='),
    ('controller', 'limits.linear_max_acceleration_mps2', 0.0, 'must be > 0'),
    ('controller', 'use_sim_time', False, 'read-only'),
    ('plant', 'use_sim_time', False, 'read-only'),
    ('plant', 'payload.mass_kg', -1.0, 'out of range'),
])
def test_meaningless_parameters_are_refused_with_a_reason(graph, node, name, value, words):
    ok, reason = _set(graph, node, name, value)
    assert not ok and words in reason, (ok, reason)


def test_a_meaningful_limit_is_accepted(graph):
    assert _set(graph, 'controller', 'limits.linear_max_velocity_mps', 1.5) == (True, '')


def _lost_reliable(message: str) -> dict[str, int]:
    """Topic -> count of a recorder status's losses, but /clock: best effort by ROS convention (ClockQoS, keep
    last 1), so a loaded machine drops some before any reader sees them; every message's stamp has its time."""
    if ' messages lost: ' not in message:
        return {}
    pairs = (item.rsplit(' ', 1) for item in message.split(': ', 1)[1].split(', '))
    return {topic: int(n) for topic, n in pairs if topic != '/clock' and int(n)}


# The recorder counts joint_states losses on the stream's grid of stamps (nodes/input_loss.StampGaps), paused
# while the topic has a second publisher (PausedWhileCrowded). Run it many times with
# bench/bench_live_change.py --test test/test_attack_live.py --runs 20.
def test_recorder_kept_the_whole_graph_through_the_attacks(graph):
    """Last in the module: the recorder, stopped by SIGINT, lost nothing and its bag reads back complete."""
    import signal

    from evarobot_lowlevel.bag.reader import read_bag

    nodes, view, bag = graph
    assert view.recorder, 'no recorder status on /diagnostics'
    lost = [m for m in view.recorder if _lost_reliable(m)]
    assert not lost, (lost[-3:], nodes.log('recorder_node')[-3000:])
    recorder = nodes.procs['recorder_node']
    recorder.send_signal(signal.SIGINT)
    recorder.wait(timeout=10)
    js = read_bag(bag, ['/joint_states']).topics['/joint_states']
    # Every plant sample the probe received up to the recorder's last one is in the bag, at its stamp, from
    # the first: the plant waits for joint_states' three readers (with two it once started before the
    # recorder's had matched, and the bag began 72 ms in). After its last: what was still queued for the
    # recorder when SIGINT came (a loaded machine: a few hundred ms). The plant's stamps are whole steps
    # (1 ms); the forger's are half a step off, and those on no clock of the graph are logged at their arrival.
    recorded = set(js.t_ns.tolist())
    assert len(recorded) > 1000, js.count
    last = max(recorded)
    seen = [stamp for stamp, _ in view.js if stamp <= last and stamp % 1_000_000 == 0]
    assert min(recorded) <= min(seen), (min(recorded), min(seen))
    missing = [stamp for stamp in seen if stamp not in recorded]
    assert len(seen) > 1000 and not missing, (len(seen), len(missing), missing[:5], nodes.log('recorder_node')[-2000:])
