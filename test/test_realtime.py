"""`evarobot run --mode realtime`: lockstep paced to the wall clock at --real-time-factor.

The same results as lockstep (pose and estimates to 1e-9), /clock published and every node on sim time,
and the wall time of the stepping within 2 % of duration / factor, also while another process keeps a
core busy.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT, evarobot
from dds_domains import free_domain

pytest.importorskip('rclpy')

DURATION_S = 5.0
SAME = ('payload_estimate_kg', 'mass_std_kg', 'd_estimate_m', 'inertia_estimate_kg_m2', 'peak_voltage_v')


def _run(tmp: Path, name: str, *flags: str, duration: float = DURATION_S) -> dict:
    out = tmp / f'{name}.json'
    proc = evarobot('run', '--duration', duration, '--quiet', '--json', out, *flags, domain=free_domain(),
                    timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert 'Traceback' not in proc.stderr
    return json.loads(out.read_text())


def _same_results(a: dict, b: dict) -> None:
    ra, rb = a['robots'][0], b['robots'][0]
    assert ra['steps'] == rb['steps'] == int(DURATION_S * 1000)
    assert ra['final_pose'] == pytest.approx(rb['final_pose'], abs=1e-9, rel=0)
    for key in SAME:
        assert ra[key] == pytest.approx(rb[key], abs=1e-9, rel=0), key
    assert rb['timeouts'] == 0 and rb['zero_voltage_steps'] == 0


def test_realtime_equals_lockstep_and_keeps_the_wall_clock(tmp_path: Path) -> None:
    """Factor 1 on an idle core and with a busy one: same results as lockstep, wall time ±2 %; factor 0.5
    takes twice the wall time.

    The wall-time target needs a machine that steps the graph faster than real time with a core to
    spare: when the lockstep run of the same test manages less than 1.5x real time (other work on the
    machine), the results are still compared but the timing is skipped, with the figures.
    """
    lockstep = _run(tmp_path, 'lockstep')
    paced = _run(tmp_path, 'realtime', '--mode', 'realtime')
    _same_results(lockstep, paced)
    busy = subprocess.Popen([PYTHON, '-c', 'while True: pass'])  # keeps one core busy
    try:
        loaded = _run(tmp_path, 'loaded', '--mode', 'realtime')
    finally:
        busy.kill()
        busy.wait()
    _same_results(lockstep, loaded)
    slow = _run(tmp_path, 'slow', '--mode', 'realtime', '--real-time-factor', '0.5', duration=2.0)
    assert slow['robots'][0]['steps'] == 2000
    assert lockstep['real_time_factor'] is None and paced['real_time_factor'] == 1.0
    walls = {name: r['stepping_wall_s'] for name, r in (('idle', paced), ('busy core', loaded), ('factor 0.5', slow))}
    capacity = lockstep['achieved_real_time_factor']
    if capacity < 1.5:
        pytest.skip(f'this machine runs the graph at only {capacity:.2f}x real time now; wall times {walls}')
    for result, factor in ((paced, 1.0), (loaded, 1.0), (slow, 0.5)):
        wall = result['stepping_wall_s']
        assert wall == pytest.approx(result['duration_s'] / factor, rel=0.02), (factor, wall,
                                                                                 result['robots'][0]['late_steps'])
        assert result['achieved_real_time_factor'] == pytest.approx(factor, rel=0.02)


def test_realtime_publishes_clock_and_runs_every_node_on_sim_time(tmp_path: Path) -> None:
    """The recorded /clock: one message every --clock-every steps; every node's use_sim_time is true."""
    from evarobot_lowlevel.commands.run_setup import node_parameters
    from evarobot_lowlevel.sim.params import Scenario

    out = tmp_path / 'run.json'
    proc = evarobot('run', '--mode', 'realtime', '--duration', '1', '--quiet', '--bag', tmp_path / 'bag',
                    '--json', out, domain=free_domain(), timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    robot = json.loads(out.read_text())['robots'][0]
    assert robot['recorded']['/clock'] == 1000 // 10 + 1
    args = argparse.Namespace(mode='realtime', real_time_factor=1.0, storage='mcap', trajectory=None)
    params = node_parameters(Scenario(), args, None)
    assert all(values['use_sim_time'] is True for values in params.values())
    assert params['plant']['mode'] == 'realtime'


def test_bad_real_time_factor_is_one_line_and_exit_2() -> None:
    proc = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'run', '--mode', 'realtime', '--real-time-factor', '0'],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and '--real-time-factor' in proc.stderr and 'Traceback' not in proc.stderr
