"""ROS conventions of the live graph: per-robot diagnostic names, rosbag2's QoS, teleop bags, parameters."""

from __future__ import annotations

from dds_domains import free_domain

import collections
import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_nodes_harness import dds_env

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']


def _statuses(bag: Path) -> list[tuple[str, str, dict[str, str]]]:
    """(name, hardware_id, values) of every status on a bag's /diagnostics."""
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=conns):
            for st in reader.deserialize(raw, conn.msgtype).status:
                out.append((st.name, st.hardware_id, {kv.key: kv.value for kv in st.values}))
    return out


@pytest.mark.timeout(150)
def test_two_robots_share_no_diagnostic_status(tmp_path: Path) -> None:
    """Two robots in one run: every status is named by its node's full name with the robot's hardware_id,
    none is shared, and each bag folder is named after its robot's namespace."""
    bag = tmp_path / 'bags'
    cmd = [*EVAROBOT, 'run', '--duration', '2.5', '--quiet', '--namespace', 'robot1', '--namespace', 'robot2',
           '--robot-payload', '0', '--robot-payload', '10', '--set', 'controller.feedforward=adaptive',  # its status too
           '--bag', str(bag), '--json', str(tmp_path / 'r.json')]
    proc = subprocess.run(cmd, env=dds_env(free_domain()), capture_output=True, text=True, timeout=140)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in bag.iterdir() if p.is_dir()) == ['robot1', 'robot2']  # beside the output marker
    robots = json.loads((tmp_path / 'r.json').read_text())['robots']
    assert [r['bag'] for r in robots] == [str(bag / 'robot1'), str(bag / 'robot2')]
    statuses = _statuses(bag / 'robot1')  # /diagnostics is global: robot1's bag holds both robots' statuses
    by_name: dict[str, set[tuple[str, str]]] = collections.defaultdict(set)
    for name, hw, values in statuses:
        by_name[name].add((hw, values.get('namespace', '')))
    for ns in ('robot1', 'robot2'):
        for node in ('plant', 'controller', 'estimator', 'recorder'):
            assert f'/{ns}/{node}' in by_name, (ns, node, sorted(by_name))
    for name, owners in by_name.items():
        ns = name.split('/')[1]
        assert {hw for hw, _ in owners} == {ns}, (name, owners)  # one robot's hardware_id per name
        assert {v for _, v in owners} <= {'', f'/{ns}'}, (name, owners)  # and only that robot's values
    last = {ns: [float(v['payload_kg']) for n, _, v in statuses if n == f'/{ns}/estimator'][-1]
            for ns in ('robot1', 'robot2')}
    assert last['robot1'] < 5.0 < last['robot2'], last  # 0 kg and 10 kg, each under its own name


def test_status_names_of_the_contract() -> None:
    """Full names per namespace; legacy names are the root robot's."""
    from evarobot_lowlevel.interfaces import contract

    assert contract.status_name('', 'estimator') == '/estimator' == contract.DIAGNOSTIC_NAME
    assert contract.status_name('/robot1/', 'plant') == '/robot1/plant'
    assert contract.hardware_id('/') == 'evarobot' and contract.hardware_id('/a/b') == 'a/b'
    assert contract.is_status_of('/robot1/estimator', 'estimator', '/robot1')
    assert not contract.is_status_of('/robot2/estimator', 'estimator', '/robot1')
    assert not contract.is_status_of('/robot1/estimator: joint_states guard', 'estimator')
    assert contract.is_status_of('evarobot_lowlevel/estimator', 'estimator', '/')
    assert not contract.is_status_of('evarobot_lowlevel/estimator', 'estimator', '/robot1')


def _bag_qos_and_distro(bag: Path) -> tuple[dict[str, list], str]:
    """Offered QoS per topic and ros_distro of a bag's metadata.yaml."""
    import yaml
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return qos, meta['ros_distro']


@pytest.mark.timeout(150)
def test_clock_is_recorded_as_rosbag2_clock_qos_live_and_offline(tmp_path: Path) -> None:
    """/clock best effort keep-last 1 in the live and the offline bag; ros_distro is the distro."""
    from rosbags.interfaces import QosReliability

    env = dds_env(free_domain())
    env.pop('ROS_DISTRO', None)
    live, offline = tmp_path / 'live', tmp_path / 'offline'
    for cmd in (['run', '--duration', '0.5', '--quiet', '--bag', str(live)],
                ['sim', '--duration', '0.5', '--bag', str(offline)]):
        proc = subprocess.run([*EVAROBOT, *cmd], env=env, capture_output=True, text=True, timeout=140)
        assert proc.returncode == 0, proc.stderr
    for bag in (live, offline):
        qos, distro = _bag_qos_and_distro(bag)
        assert distro == 'kilted', bag
        assert [(q.reliability, q.depth) for q in qos['/clock']] == [(QosReliability.BEST_EFFORT, 1)], bag


@pytest.mark.timeout(60)
def test_recorder_takes_clock_from_best_effort_and_reliable_publishers(tmp_path: Path) -> None:
    """A best-effort /clock (rosbag2, `evarobot play`, the plant) and a reliable one are both recorded."""
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import Reader
    from rosgraph_msgs.msg import Clock

    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import CLOCK_QOS
    from evarobot_lowlevel.nodes.recorder_node import RecorderNode
    from test_nodes_harness import Probe

    probe = Probe(free_domain())
    bag = tmp_path / 'bag'
    rec = RecorderNode(context=probe.context, parameter_overrides=[Parameter('bag_path', value=str(bag))])
    probe.executor.add_node(rec)
    try:
        pubs = [probe.node.create_publisher(Clock, '/clock', CLOCK_QOS),
                probe.node.create_publisher(Clock, '/clock', QoSProfile(depth=10,
                                                                          reliability=ReliabilityPolicy.RELIABLE))]
        assert probe.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs), 20)
        for k in range(1, 21):
            msg = Clock()
            messages.set_stamp(msg.clock, k * 1_000_000)
            pubs[k % 2].publish(msg)
            probe.spin_until(lambda: False, 0.01)
        assert probe.spin_until(lambda: rec.counts['/clock'] >= 20, 10), rec.counts['/clock']
    finally:
        rec.close()
        probe.executor.remove_node(rec)
        rec.destroy_node()
        probe.close()
    with Reader(bag) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}['/clock'] == 20


@pytest.mark.timeout(240)
def test_teleop_bag_reestimates_the_live_estimate(tmp_path: Path) -> None:
    """test_teleop's drive, recorded: the bag has cmd_vel_unstamped, and `evarobot estimate` of it gives
    the live estimator's last payload estimate within 0.05 kg (the reference of the three kinds of command
    timed as the live nodes time them)."""
    import csv
    import signal

    import numpy as np
    from geometry_msgs.msg import Twist, TwistStamped
    from nav_msgs.msg import Odometry

    from evarobot_lowlevel.bag.reader import read_bag
    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import SLOW_QOS
    from test_nodes_harness import Probe, publish_command

    domain = free_domain()
    bag, out_csv = tmp_path / 'teleop', tmp_path / 'est.csv'
    proc = subprocess.Popen([*EVAROBOT, 'run', '--trajectory', 'none', '--mode', 'realtime', '--duration', '60',
                             '--payload', '5', '--noise-std', '0', '--quiet', '--bag', str(bag)],
                            env=dds_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    probe = Probe(domain)
    try:
        gt: list[int] = []
        probe.node.create_subscription(Odometry, 'ground_truth', lambda m: gt.append(messages.ns_of(m.header.stamp)),
                                       SLOW_QOS)
        stamped = probe.node.create_publisher(TwistStamped, 'cmd_vel', 10)
        unstamped = probe.node.create_publisher(Twist, 'cmd_vel_unstamped', 10)
        assert probe.spin_until(lambda: len(gt) > 25 and stamped.get_subscription_count() >= 3
                                and unstamped.get_subscription_count() >= 3, 90), proc.poll()
        for kind, v, w in (('wall', 0.4, 0.3), ('unstamped', -0.3, -0.6), ('sim', 0.25, 0.8)):  # test_teleop's
            publish_command(probe, stamped, unstamped, kind, v, w, 2.0, 20.0, lambda: gt[-1])
            last = gt[-1]
            assert probe.spin_until(lambda: gt[-1] >= last + 1_000_000_000, 30)  # 1 s at rest
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
        assert proc.returncode == 130, stderr
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        probe.close()
    from rosbags.highlevel import AnyReader

    recorded = read_bag(bag, ['/cmd_vel_unstamped'])
    assert recorded.get('/cmd_vel_unstamped') is not None and recorded.get('/cmd_vel_unstamped').count >= 20
    with AnyReader([bag]) as reader:  # the live estimator's last estimate
        conns = [c for c in reader.connections if c.topic == '/estimator/inertia']
        last = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)][-1]
    t_last, live_m = messages.ns_of(last.header.stamp), last.inertia.m
    est = subprocess.run([*EVAROBOT, 'estimate', str(bag), '--csv', str(out_csv)], env=dds_env(domain),
                         capture_output=True, text=True, timeout=120)
    assert est.returncode == 0, est.stderr
    assert 'no /cmd_vel' not in est.stdout and 'cmd_vel_unstamped' in est.stdout, est.stdout
    with open(out_csv, newline='') as fh:
        rows = list(csv.DictReader(fh))
    times = np.array([float(r['time_s']) for r in rows])
    row = rows[int(np.argmin(np.abs(times - t_last * 1e-9)))]
    assert abs(float(row['time_s']) - t_last * 1e-9) < 0.011, (row['time_s'], t_last)
    # an arrival-timed command is the reference from the sample after its arrival, as live (replay/inputs.py);
    # paired with the sample of its arrival instead, the re-estimate was 0.5 kg off, or still at the prior
    assert float(row['payload_kg']) > 1.0, row
    assert abs(live_m - float(row['mass_kg'])) < 0.05, (row['mass_kg'], live_m)


def test_a_condition_that_lasts_150_s_is_logged_at_most_five_times() -> None:
    """RepeatedLog: every control step of 150 s (1 kHz) braking gives 3 lines, each with its count."""
    from evarobot_lowlevel.nodes.logs import RepeatedLog

    lines: list[str] = []
    log = RepeatedLog(lines.append, 'cmd_vel timed out: braking to rest')
    for k in range(150_000):
        log(k * 1e-3)
    assert 1 <= len(lines) <= 5 and log.total == 150_000, lines
    assert lines[-1].endswith('in all]') and '150000' not in lines[0]
    log.clear()  # the condition ended (a command came): the next one is said at once
    assert log(150.5) and len(lines) in (2, 3, 4, 5, 6)


@pytest.mark.timeout(240)
def test_idle_robot_says_cmd_vel_timed_out_once_then_rarely(tmp_path: Path) -> None:
    """One command, then idle (lockstep paced to the wall clock, 12 s): "cmd_vel timed out" twice at most (at
    once, then 10 s later with its count), not once a second; the plant says when its scenario ends."""
    import signal

    from geometry_msgs.msg import Twist

    from test_nodes_harness import Probe, wait_for_plant_start

    domain = free_domain()
    proc = subprocess.Popen([*EVAROBOT, 'run', '--trajectory', 'none', '--duration', '12', '--mode', 'realtime'],
                            env=dds_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    probe = Probe(domain)
    try:
        # The publisher first, so that the run's nodes match it while they start, and the plant paced: unpaced,
        # 12 s of plant time took 2 s, and in one loaded CI run a publisher made once the plant ran was not
        # matched before the run ended.
        pub = probe.node.create_publisher(Twist, 'cmd_vel_unstamped', 10)
        wait_for_plant_start(proc)
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 2 or proc.poll() is not None, 30)
        assert pub.get_subscription_count() >= 2, 'the run ended before the probe was matched'
        msg = Twist()
        msg.linear.x = 0.2
        pub.publish(msg)
        probe.spin_until(lambda: False, 0.2)
        _, stderr = proc.communicate(timeout=200)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
        probe.close()
    assert proc.returncode == 0, stderr
    lines = [ln for ln in stderr.splitlines() if ln.startswith('[')]  # ROS log lines
    timeouts = [ln for ln in lines if 'cmd_vel timed out' in ln]
    assert 1 <= len(timeouts) <= 2, timeouts
    assert len(timeouts) == 1 or 'times in the last' in timeouts[1], timeouts  # counted
    end = [ln for ln in lines if 'scenario finished' in ln]
    assert len(end) == 1 and 'holding' in end[0], lines


def _node(domain: int, exe: str, *args: str, log: Path | None = None,
          env: dict[str, str] | None = None) -> subprocess.Popen:
    out = subprocess.PIPE if log is None else open(log, 'w')  # noqa: SIM115 - the child holds it
    return subprocess.Popen([sys.executable, '-m', 'evarobot_lowlevel.nodes', exe, '--ros-args', *args],
                            env=env or dds_env(domain), stdout=out, stderr=subprocess.STDOUT, text=True)


def _stop_once_said(proc: subprocess.Popen, log: Path, text: str, timeout_s: float = 60.0) -> str:
    """SIGINT a node 3 s after `text` is in its log (a loaded machine starts it late); the whole log."""
    import signal
    import time

    end = time.monotonic() + timeout_s
    while text not in log.read_text() and time.monotonic() < end and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(3.0)  # a few more polls of the subscriber count: a second line would come now
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=30)
    return log.read_text()


@pytest.mark.timeout(150)
def test_plant_exits_at_the_end_of_its_scenario_when_told(tmp_path: Path) -> None:
    """at_end:=exit: the plant logs the end and exits 0 by itself; a plant waiting for subscribers says so once."""
    domain = free_domain()
    plant = _node(domain, 'plant_node', '-p', 'mode:=async', '-p', 'sim.duration_s:=0.5', '-p', 'at_end:=exit',
                  '-p', 'wait_for_subscribers:=0')
    out, _ = plant.communicate(timeout=100)
    assert plant.returncode == 0, out
    assert 'scenario finished: 500 steps' in out and 'exiting (at_end: exit)' in out, out
    log = tmp_path / 'waiting.log'
    out = _stop_once_said(_node(domain, 'plant_node', '-p', 'wait_for_subscribers:=2', log=log), log, 'waiting for')
    assert out.count('waiting for 2 subscribers of joint_states') == 1, out


@pytest.mark.timeout(150)
def test_a_slow_setting_is_said_once_and_the_defaults_say_nothing(tmp_path: Path) -> None:
    """The SingleThreadedExecutor and /clock every step each give one line; the defaults neither."""
    domain = free_domain()
    args = ('-p', 'wait_for_subscribers:=2')
    logs = [tmp_path / 'slow.log', tmp_path / 'default.log']
    slow = _node(domain, 'plant_node', *args, '-p', 'clock_every_steps:=1', log=logs[0],
                 env=dict(dds_env(domain), EVAROBOT_EXECUTOR='single'))
    env = dds_env(domain)
    env.pop('EVAROBOT_EXECUTOR', None)
    default = _node(domain, 'plant_node', *args, '-r', '__ns:=/other', log=logs[1], env=env)
    outs = [_stop_once_said(proc, log, 'waiting for') for proc, log in ((slow, logs[0]), (default, logs[1]))]
    assert outs[0].count('EVAROBOT_EXECUTOR=single: the SingleThreadedExecutor is slower') == 1, outs[0]
    assert outs[0].count('clock_every_steps 1: /clock this often is slower') == 1, outs[0]
    assert 'waiting for 2 subscribers' in outs[1], outs[1]  # it came as far
    assert 'slower' not in outs[1], outs[1]


@pytest.mark.timeout(60)
def test_a_parameter_of_the_wrong_type_says_what_it_expected() -> None:
    """An integer for a double: one line saying what was expected, exit 2 (not rclpy's type numbers)."""
    proc = _node(free_domain(), 'plant_node', '-p', 'sim.duration_s:=3')
    out, _ = proc.communicate(timeout=50)
    assert proc.returncode == 2, out
    assert 'sim.duration_s: expected a double, got integer 3' in out, out
    assert 'Traceback' not in out


def test_type_error_texts() -> None:
    """The reason for each kind of mismatch."""
    from evarobot_lowlevel.nodes.ros_parameters import type_error

    assert type_error('a', float, 3) == 'a: expected a double, got integer 3'
    assert type_error('b', int, 2.5) == 'b: expected an integer, got double 2.5'
    assert type_error('c', bool, 'yes') == "c: expected a bool, got string 'yes'"
    assert type_error('d', str, True) == 'd: expected a string, got bool true'
    assert type_error('e', float, 1.0) is None
