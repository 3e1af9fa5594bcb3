"""Excitation on demand in the live graph (trajectory.excitation): `evarobot run` in lockstep adds the core's
multisine to the cmd_vel it records; off is the reference itself, always follows `evarobot sim`, auto follows
the estimator's wish on /diagnostics, and a trajectory node with no estimator keeps the gate closed."""

from __future__ import annotations

from dds_domains import free_domain

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from test_nodes_harness import Nodes, Probe, dds_env

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']
PAYLOAD_KG, SEED = 5.0, 7


def live_run(tmp_path: Path, name: str, duration_s: float, settings: dict[str, object]) -> tuple[dict, Path]:
    """`evarobot run` (lockstep) with `settings`: the robot's result and the bag."""
    out, bag = tmp_path / f'{name}.json', tmp_path / name
    sets = [a for key, value in settings.items() for a in ('--set', f'{key}={value}')]
    cmd = [*EVAROBOT, 'run', '--duration', str(duration_s), '--seed', str(SEED), '--payload', str(PAYLOAD_KG),
           '--quiet', *sets, '--bag', str(bag), '--json', str(out)]
    proc = subprocess.run(cmd, env=dds_env(free_domain()), capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    robot = json.loads(out.read_text())['robots'][0]
    assert robot['timeouts'] == 0 and robot['stale_commands'] == 0, robot
    return robot, bag


def scenario(duration_s: float, settings: dict[str, object]):
    """The run's scenario, as `evarobot sim` takes it."""
    from evarobot_lowlevel.sim.params import load_scenario

    return load_scenario(None, {'sim.duration_s': duration_s, 'disturbance.seed': SEED,
                                'payload.mass_kg': PAYLOAD_KG, **settings})


def recorded(bag: Path, sc) -> tuple[np.ndarray, dict[str, list[dict[str, str]]]]:
    """(stamp s, cmd_vel v - reference v, cmd_vel w - reference w, reference v, reference w) per recorded
    cmd_vel, and the /diagnostics values of the estimator and the trajectory node, in order."""
    from evarobot_lowlevel.bag.reader import read_bag
    from evarobot_lowlevel.interfaces import contract
    from evarobot_lowlevel.trajectory.scaling import scaled_trajectory

    data = read_bag(bag, topics=[], raw_topics=['/cmd_vel', '/diagnostics'])
    ts = contract.typestore()
    traj, _ = scaled_trajectory(sc)
    rows = []
    for raw in data.topics['/cmd_vel'].raw:
        msg = ts.deserialize_cdr(bytes(raw), 'geometry_msgs/msg/TwistStamped')
        t = (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) * 1e-9  # as the node takes it
        v, w = traj.at(t)[3:]
        rows.append((t, msg.twist.linear.x - v, msg.twist.angular.z - w, v, w))
    names = {contract.status_name('', n): n for n in (contract.ESTIMATOR_NODE, contract.TRAJECTORY_NODE)}
    statuses: dict[str, list[dict[str, str]]] = {n: [] for n in names.values()}
    for raw in data.topics['/diagnostics'].raw:
        for st in ts.deserialize_cdr(bytes(raw), 'diagnostic_msgs/msg/DiagnosticArray').status:
            if st.name in names:
                statuses[names[st.name]].append({kv.key: kv.value for kv in st.values})
    return np.array(rows), statuses


@pytest.mark.timeout(300)
def test_off_records_the_reference_and_always_the_core_excitation_as_evarobot_sim(tmp_path: Path) -> None:
    from evarobot_lowlevel.sim.run import simulate
    from evarobot_lowlevel.trajectory.excitation import excitation_constants, excite

    duration_s = 3.0
    _, bag = live_run(tmp_path, 'off', duration_s, {})
    cmd, statuses = recorded(bag, scenario(duration_s, {}))
    assert len(cmd) >= 3000
    assert np.all(cmd[:, 1] == 0.0) and np.all(cmd[:, 2] == 0.0)  # exactly the offline reference
    assert statuses['trajectory'] == []  # off: no status of its own

    always = {'trajectory.excitation': 'always'}
    robot, bag = live_run(tmp_path, 'always', duration_s, always)
    sc = scenario(duration_s, always)
    cmd, statuses = recorded(bag, sc)
    xc = excitation_constants(sc.trajectory, sc.limits, math.nan, sc.sim.control_period_s)
    expected = np.array([excite(t, v, w, 1.0, xc) for t, v, w in cmd[:, [0, 3, 4]]])
    np.testing.assert_array_equal(cmd[:, 1], expected[:, 0] - cmd[:, 3])
    np.testing.assert_array_equal(cmd[:, 2], expected[:, 1] - cmd[:, 4])
    peak = sc.trajectory.excitation_v_mps
    assert 0.9 * peak < np.max(np.abs(cmd[:, 1])) <= peak + 1e-12  # the multisine, within its peak
    margin, lim = sc.trajectory.limit_margin, sc.limits
    v_cmd = cmd[:, 1] + cmd[:, 3]
    if lim.linear_has_velocity_limits:
        assert np.all((v_cmd <= margin * lim.linear_max_velocity_mps + 1e-12) | (v_cmd <= cmd[:, 3]))
        assert np.all((v_cmd >= margin * lim.linear_min_velocity_mps - 1e-12) | (v_cmd >= cmd[:, 3]))
    last = statuses['trajectory'][-1]
    assert last['excitation'] == 'always' and float(last['excitation_gate']) == 1.0
    assert last['estimator_heard'] == '0'  # always listens to no estimator, and does not miss one
    assert float(last['excitation_active_s']) == pytest.approx(duration_s, abs=0.01)
    # The controller followed it as the offline loop does: the same final pose.
    pose = simulate(sc).true_state[-1]
    assert math.hypot(robot['final_pose'][0] - pose[0], robot['final_pose'][1] - pose[1]) < 1e-6
    plain = simulate(scenario(duration_s, {})).true_state[-1]
    assert math.hypot(plain[0] - pose[0], plain[1] - pose[1]) > 1e-4  # the excitation mattered


@pytest.mark.timeout(300)
def test_auto_excites_while_the_estimator_wants_it_and_closes_once_its_std_is_small(tmp_path: Path) -> None:
    target_kg = 0.5  # reached after about 2 s at 5 kg
    auto = {'trajectory.excitation': 'auto', 'trajectory.excitation_fade_s': 0.2,
            'estimator.target_payload_std_kg': target_kg, 'estimator.target_recent_std_kg': 0.0}  # own std only
    duration_s = 6.0
    robot, bag = live_run(tmp_path, 'auto', duration_s, auto)
    sc = scenario(duration_s, auto)
    cmd, statuses = recorded(bag, sc)
    est, traj = statuses['estimator'], statuses['trajectory']
    assert len(est) >= 6 and len(traj) >= 6
    for e in est:  # the loop's rule (sim/feed.py excitation_wanted) on the estimator's own std, which the
        std = float(e['mass_std_kg'])  # published one (with the drift check's widening) is never below
        if 0.0 < std <= target_kg and e['candidate'] == '0':
            assert e['wants_excitation'] == '0', e
    assert est[0]['wants_excitation'] == '1' and est[-1]['wants_excitation'] == '0', est
    assert any(t['excitation_gate'] == '1' and t['wants_excitation'] == '1' for t in traj[1:3]), traj
    final = traj[-1]
    assert final['excitation_gate'] == '0' and final['wants_excitation'] == '0' and final['estimator_heard'] == '1'
    active_s = float(final['excitation_active_s'])
    assert 1.0 < active_s < duration_s - 2.0, traj
    early, late = cmd[(cmd[:, 0] > 0.1) & (cmd[:, 0] < 1.0)], cmd[cmd[:, 0] > duration_s - 1.5]
    assert np.max(np.abs(early[:, 1])) > 0.5 * sc.trajectory.excitation_v_mps  # on while the std is high
    assert np.all(late[:, 1] == 0.0) and np.all(late[:, 2] == 0.0)  # closed: the reference itself
    assert np.max(np.abs(cmd[:, 1])) <= sc.trajectory.excitation_v_mps + 1e-12
    # The recorded cmd_vel is the reference the estimator used: `evarobot estimate` on the bag agrees.
    csv = tmp_path / 'estimate.csv'
    proc = subprocess.run([*EVAROBOT, 'estimate', str(bag), '--csv', str(csv), '--no-progress'],
                          env=dds_env(free_domain()), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = csv.read_text().splitlines()
    payload_at = lines[0].split(',').index('payload_kg')
    assert float(lines[-1].split(',')[payload_at]) == pytest.approx(robot['payload_estimate_kg'], abs=1e-9)


@pytest.mark.timeout(120)
def test_auto_without_an_estimator_keeps_the_gate_closed_and_says_so_once(tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from geometry_msgs.msg import TwistStamped

    from evarobot_lowlevel.interfaces import contract
    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS
    from evarobot_lowlevel.trajectory.scaling import scaled_trajectory

    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    statuses: list[tuple[int, dict[str, str]]] = []
    cmd: list[tuple[int, float, float]] = []
    try:
        diag_sub = probe.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
            (s.level, {kv.key: kv.value for kv in s.values}) for s in m.status
            if s.name == contract.status_name('', contract.TRAJECTORY_NODE)), SLOW_QOS)
        cmd_sub = probe.node.create_subscription(TwistStamped, 'cmd_vel', lambda m: cmd.append(
            (messages.ns_of(m.header.stamp), m.twist.linear.x, m.twist.angular.z)),
                                                 STEP_QOS)
        params = {'use_sim_time': True, 'sim.duration_s': 3.0, 'payload.mass_kg': PAYLOAD_KG,
                  'trajectory.excitation': 'auto', 'excitation_stale_s': 0.5}
        for exe in ('controller_node', 'trajectory_node'):
            nodes.start(exe, params)
        # The 0 s status is published once, on a volatile topic: the probe must have matched the
        # trajectory node's publishers (and the controller's /diagnostics) before the plant's clock starts.
        assert probe.spin_until(lambda: diag_sub.get_publisher_count() >= 2 and cmd_sub.get_publisher_count() >= 1,
                                60), nodes.log('trajectory_node')
        nodes.start('plant_node', {**params, 'wait_for_subscribers': 2})
        assert probe.spin_until(lambda: len(statuses) >= 4, 90), (statuses, nodes.log('trajectory_node'))  # 0-3 s
    finally:
        nodes.stop()
        probe.close()
    log = nodes.log('trajectory_node')
    assert log.count('no estimator wish for 0.5 s') == 1, log
    assert all(v['excitation_gate'] == '0' and v['estimator_heard'] == '0' for _, v in statuses), statuses
    assert statuses[0][0] == DiagnosticStatus.OK and statuses[-1][0] == DiagnosticStatus.WARN, statuses
    assert all(float(v['excitation_active_s']) == 0.0 for _, v in statuses)
    traj, _ = scaled_trajectory(scenario(3.0, {'trajectory.excitation': 'auto'}))
    assert len(cmd) > 2000
    assert all((v, w) == traj.at(t_ns * 1e-9)[3:] for t_ns, v, w in cmd)  # never excited
