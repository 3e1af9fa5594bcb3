"""`evarobot play`: estimator_node on a played `evarobot sim` bag publishes the recorded estimates."""

from __future__ import annotations

from dds_domains import free_domain

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.replay.playback import Playback, parse_remaps
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.errors import BagError

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def env(domain: int) -> dict[str, str]:
    return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(domain)}


# Records what estimator_node publishes until a /diagnostics report counts `expected` samples.
LISTENER = """
import json, sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import InertiaStamped
from std_msgs.msg import Float64
from diagnostic_msgs.msg import DiagnosticArray
expected, timeout = int(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('bag_test_listener')
got = {'inertia': [], 'payload': [], 'diag': []}
qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
ns = lambda s: s.sec * 10**9 + s.nanosec
node.create_subscription(InertiaStamped, '/estimator/inertia', lambda m: got['inertia'].append(
    [ns(m.header.stamp), m.inertia.m, m.inertia.com.x, m.inertia.izz]), qos)
node.create_subscription(Float64, '/estimator/payload_mass', lambda m: got['payload'].append(m.data), qos)
node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: got['diag'].append(
    {'t_ns': ns(m.header.stamp), **{kv.key: kv.value for kv in m.status[0].values}}), qos)
topics = ('/estimator/inertia', '/estimator/payload_mass', '/diagnostics')
end = time.monotonic() + 60
while time.monotonic() < end and not all(node.count_publishers(t) for t in topics):
    rclpy.spin_once(node, timeout_sec=0.05)
print('ready', flush=True)
end = time.monotonic() + timeout
while time.monotonic() < end and not any(int(d['samples']) + int(d['rejected']) >= expected for d in got['diag']):
    rclpy.spin_once(node, timeout_sec=0.05)
quiet = time.monotonic() + 1.0
while time.monotonic() < quiet:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps(got), flush=True)
"""


@pytest.fixture(scope='module')
def sim_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('play') / 'sim'
    res = subprocess.run([str(BIN / 'python'), '-m', 'evarobot_lowlevel', 'sim', '--duration', '3', '--payload', '10',
                          '--bag', str(path)],
                         cwd=ROOT, env=env(free_domain()), capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return path


def test_estimator_node_on_played_bag_reproduces_recorded_estimates(sim_bag):
    e = env(free_domain())
    procs: list[subprocess.Popen[str]] = []
    try:
        node = subprocess.Popen([str(BIN / 'estimator_node'), '--ros-args', '-p', 'use_sim_time:=true',
                                 '-p', 'estimator.mode:=robust'], cwd=ROOT, env=e, text=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        procs.append(node)
        listener = subprocess.Popen([str(BIN / 'python'), '-c', LISTENER, '3001', '90'], cwd=ROOT, env=e, text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(listener)
        assert listener.stdout.readline().strip() == 'ready', listener.stderr.read()
        # Rate 1 keeps up on a loaded 2-core machine (the node needs ~0.1 ms per message); only the inputs
        # are played, /clock is generated from bag time.
        play = subprocess.run([str(BIN / 'evarobot'), 'play', str(sim_bag), '--topics', '/joint_states', '/cmd_vel',
                               '--rate', '1', '--wait-for-subscribers', '60', '--delay', '0.3'],
                              cwd=ROOT, env=e, capture_output=True, text=True, timeout=180)
        assert play.returncode == 0, play.stderr
        assert 'played /joint_states 3001, /cmd_vel 3001' in play.stdout
        out, err = listener.communicate(timeout=120)
        assert listener.returncode == 0, err
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
    got = json.loads(out)
    # Counts first: a lost joint_states or cmd_vel would shift every later estimate.
    last = got['diag'][-1]
    assert int(last['samples']) + int(last['rejected']) == 3001, last
    bag = read_bag(sim_bag, ['/estimator/inertia', '/estimator/payload_mass'])
    rec_inertia, rec_payload = bag.topics['/estimator/inertia'], bag.topics['/estimator/payload_mass']
    inertia = np.array(got['inertia'])
    assert len(inertia) == len(got['payload']) == rec_inertia.count == 151
    np.testing.assert_array_equal(inertia[:, 0].astype(np.int64), rec_inertia.t_ns)  # same samples, same stamps
    # Same Estimator code on the same samples in the same order as the simulator's kernel: equal up to
    # rounding (the offline `evarobot estimate` agrees to < 1e-15); 1e-9 leaves room, any lost or
    # mis-paired sample changes the estimates by far more (percent level).
    np.testing.assert_allclose(got['payload'], rec_payload.cols['data'], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(inertia[:, 1], rec_inertia.cols['m'], rtol=1e-9)
    np.testing.assert_allclose(inertia[:, 2], rec_inertia.cols['com_x'], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(inertia[:, 3], rec_inertia.cols['izz'], rtol=1e-9)


def test_playback_schedule_topics_remaps_and_clock(tmp_path):
    path = tmp_path / 'bag'
    write_sim_bag(path, synthetic_log(0.5))
    pb = Playback(path, ['joint_states', '/plant/true_inertia', '/clock'], parse_remaps(['joint_states:=/js']),
                  clock_hz=100.0)
    assert [(t.bag_name, t.out_name) for t in pb.topics] == [('/joint_states', '/js'),
                                                             ('/plant/true_inertia', '/plant/true_inertia')]
    assert pb.topics[1].qos.durability.name == 'TRANSIENT_LOCAL' and pb.topics[1].qos.depth == 1
    events = list(pb.events(rate=2.0, start_offset_s=0.1))
    msgs = [e for e in events if e.topic == 0]
    assert [e.bag_ns for e in msgs] == list(range(100_000_000, 500_000_001, 1_000_000))
    assert msgs[0].wall_s == 0.0 and msgs[-1].wall_s == pytest.approx(0.2)
    ticks = [e for e in events if e.topic == -1]
    assert len(ticks) == 20 + 1 and ticks[-1].bag_ns == 500_000_000  # 0.2 s wall at 100 Hz, plus the end
    walls = [e.wall_s for e in events]
    assert walls == sorted(walls)
    assert all(t.bag_ns <= 100_000_000 + 2e9 * t.wall_s + 1 for t in ticks)
    assert Playback(path, ['/clock'], clock_hz=0).topics[0].bag_name == '/clock'
    with pytest.raises(BagError, match='no topic /nope'):
        Playback(path, ['/nope'])
    with pytest.raises(BagError, match='FROM:=TO'):
        parse_remaps(['a=b'])


def test_play_bad_input_one_line_exit_2(tmp_path):
    for args, text in [((tmp_path / 'none',), 'no such file'), ((tmp_path, '--rate', '0'), 'must be'),
                       ((tmp_path,), 'no metadata.yaml')]:
        res = subprocess.run([str(BIN / 'evarobot'), 'play', *map(str, args)], cwd=ROOT, env=env(free_domain()),
                             capture_output=True, text=True, timeout=60)
        assert res.returncode == 2 and 'Traceback' not in res.stderr and text in res.stderr, res.stderr
