"""The live graph with joint_states at 100 Hz, 2464 counts and no effort agrees with `evarobot sim`."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from dds_domains import free_domain
from test_nodes_harness import dds_env

pytest.importorskip('rclpy')

FLAGS = ['--duration', '3', '--seed', '7', '--payload', '5', '--joint-states-rate', '100', '--effort', 'false',
         '--counts-per-rev', '2464']


def test_live_graph_at_100hz_without_effort_agrees_with_sim(tmp_path: Path) -> None:
    from evarobot_lowlevel.sim.params import load_scenario
    from evarobot_lowlevel.sim.run import simulate

    out = tmp_path / 'run.json'
    cmd = [sys.executable, '-m', 'evarobot_lowlevel', 'run', *FLAGS, '--quiet', '--json', str(out)]
    proc = subprocess.run(cmd, env=dds_env(free_domain()), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    robot = json.loads(out.read_text())['robots'][0]
    log = simulate(load_scenario(None, {
        'sim.duration_s': 3.0, 'disturbance.seed': 7, 'payload.mass_kg': 5.0, 'joint_states.rate_hz': 100.0,
        'joint_states.effort': False, 'encoder.counts_per_rev': 2464}))
    assert robot['steps'] == log.steps and robot['timeouts'] == 0
    assert robot['estimator_samples'] == len(log.joint_states) == 301  # 100 Hz, not every step
    pose = log.true_state[-1]
    assert math.hypot(robot['final_pose'][0] - pose[0], robot['final_pose'][1] - pose[1]) < 1e-6
    assert robot['payload_estimate_kg'] == pytest.approx(log.estimates.payload_kg[-1], abs=1e-6)
