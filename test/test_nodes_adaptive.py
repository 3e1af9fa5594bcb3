"""The live graph with adaptive feedforward and a slowed-down reference agrees with `evarobot sim`; the
controller says on /diagnostics which model it uses; `evarobot analyze` compares PI alone and adaptive."""

from __future__ import annotations

from dds_domains import free_domain

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from test_nodes_harness import dds_env

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']
SETTINGS = {'controller.feedforward': 'adaptive', 'controller.feedforward_min_excitation': 0.0,
            'trajectory.period_s': 30.0}


def test_live_adaptive_controller_agrees_with_offline_and_reports_its_model(tmp_path: Path) -> None:
    from evarobot_lowlevel.analysis.tracking_compare import CONTROLLER_STATUS
    from evarobot_lowlevel.interfaces import contract
    from evarobot_lowlevel.bag.reader import read_bag
    from evarobot_lowlevel.sim.params import load_scenario
    from evarobot_lowlevel.sim.run import simulate

    out, bag = tmp_path / 'run.json', tmp_path / 'live_adaptive'
    sets = [a for name, value in SETTINGS.items() for a in ('--set', f'{name}={value}')]
    cmd = [*EVAROBOT, 'run', '--duration', '4', '--seed', '7', '--payload', '10', '--quiet', *sets,
           '--bag', str(bag), '--json', str(out)]
    proc = subprocess.run(cmd, env=dds_env(free_domain()), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    robot = json.loads(out.read_text())['robots'][0]
    assert robot['timeouts'] == 0 and robot['stale_commands'] == 0

    flat = {'sim.duration_s': 4.0, 'disturbance.seed': 7, 'payload.mass_kg': 10.0, **SETTINGS}
    log = simulate(load_scenario(None, flat))
    assert log.scenario['reference_time_stretch'] > 1.4
    pose = log.true_state[-1]
    # Same estimates at the same steps: the live controller's model follows the offline one exactly.
    assert math.hypot(robot['final_pose'][0] - pose[0], robot['final_pose'][1] - pose[1]) < 1e-6
    none = simulate(load_scenario(None, {**flat, 'controller.feedforward': 'none'}))
    assert math.hypot(none.true_state[-1][0] - pose[0], none.true_state[-1][1] - pose[1]) > 1e-4  # it mattered

    data = read_bag(bag, topics=[], raw_topics=['/diagnostics'])
    ts = contract.typestore()
    used = []
    for raw in data.topics['/diagnostics'].raw:
        for status in ts.deserialize_cdr(bytes(raw), 'diagnostic_msgs/msg/DiagnosticArray').status:
            if status.name == CONTROLLER_STATUS:
                used.append({kv.key: kv.value for kv in status.values})
    assert len(used) >= 4  # once a second
    assert all(u['feedforward'] == 'adaptive' for u in used)
    assert used[0]['source'] == 'no estimate yet' and float(used[0]['payload_kg']) == 0.0
    assert used[-1]['source'] == 'estimates' and float(used[-1]['payload_kg']) > 3.0

    # evarobot analyze: the PI alone (an offline bag) against the live adaptive run.
    pi_bag = tmp_path / 'pi_alone'
    sim = subprocess.run([*EVAROBOT, 'sim', '--duration', '4', '--seed', '7', '--payload', '10', '--bag',
                          str(pi_bag)], env=dds_env(free_domain()), capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stderr
    report = tmp_path / 'analysis'
    ana = subprocess.run([*EVAROBOT, 'analyze', str(pi_bag), str(bag), '--out', str(report)],
                         env=dds_env(free_domain()), capture_output=True, text=True, timeout=300)
    assert ana.returncode == 0, ana.stderr
    assert (report / 'tracking_pi_vs_adaptive.png').stat().st_size > 10_000
    runs = json.loads((report / 'metrics.json').read_text())['tracking_pi_vs_adaptive']['runs']
    assert runs['pi_alone']['feedforward'] == 'none' and runs['live_adaptive']['feedforward'] == 'adaptive'
