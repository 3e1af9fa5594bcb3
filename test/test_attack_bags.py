"""Attacks through bag contents (issue 31): NaN, inf and implausible values, log times that disagree with the
header stamps, arrays of the wrong length, a contract topic declared as another type, flipped bits in the
MCAP summary. Each command ends in a one-line error (exit 2), or in output that states what was dropped and
flags the estimate unreliable; never a traceback, a hang, a confident number from bad data, or a changed input.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest

from attack_bags import digest, flip_tail, float_arrays, one_line_error, rewritten, run_cases, sim_bag
from conftest import ROOT, ros_env
from dds_domains import free_domain


def _nan_estimates(log) -> None:
    log.estimates.payload_kg[::7] = np.nan


def _inf_estimates(log) -> None:
    log.estimates.d_m[::5] = np.inf


def _nan_truth(log) -> None:
    log.true_state[::50, 0] = np.nan


def _inf_truth(log) -> None:
    log.true_state[::40, 3] = -np.inf


def _huge_velocity(log) -> None:
    log.joint_vel_rad_s[::200] = 1e300


def _nan_voltage(log) -> None:
    log.voltage_v[::20] = np.nan


def _huge_effort(log) -> None:
    log.joint_effort_nm[::100] = 1e200


def _nan_positions(log) -> None:
    log.joint_pos_rad[::30, 1] = np.nan


CHANGED = {'nan_estimates': _nan_estimates, 'inf_estimates': _inf_estimates, 'nan_truth': _nan_truth,
           'inf_truth': _inf_truth, 'huge_velocity': _huge_velocity, 'nan_voltage': _nan_voltage,
           'huge_effort': _huge_effort, 'nan_positions': _nan_positions}
INPUT_DAMAGE = {'huge_velocity', 'nan_voltage', 'huge_effort', 'nan_positions', 'log_times_zero', 'voltage_len1',
                'voltage_len3', 'log_times_reversed'}  # what the estimator reads: its estimate is unreliable
REWRITTEN = {
    'log_times_zero': {'message': lambda topic, t, d: (0, d)},
    'log_times_reversed': {'message': lambda topic, t, d: (3_000_000_000 - t, d)},
    'voltage_len1': {'message': float_arrays('/wheel_voltage', lambda a: a[:1])},
    'voltage_len3': {'message': float_arrays('/wheel_voltage', lambda a: np.append(a, 0.0))},
    'joint_states_as_string': {'types': {'/joint_states': 'std_msgs/msg/String'}},
    'joint_states_as_odometry': {'types': {'/joint_states': 'nav_msgs/msg/Odometry'}},
    'cmd_vel_as_float64': {'types': {'/cmd_vel': 'std_msgs/msg/Float64'}},
}
FLIPS = [(count, tail, seed) for seed, (count, tail) in enumerate([(1, 200), (1, 3000), (5, 200), (5, 3000),
                                                                    (20, 3000), (20, 20000), (1, 60), (3, 1000),
                                                                    (50, 8000), (2, 400), (10, 100), (1, 20)])]
BAGS = ['good', *CHANGED, *REWRITTEN, *[f'flip{i}' for i in range(len(FLIPS))]]
TYPED = {'joint_states_as_string', 'joint_states_as_odometry', 'cmd_vel_as_float64'}


def _cases() -> dict[str, tuple[list[str], str]]:
    """name → (argv with {R}, expectation: 'error', 'ok', 'unreliable', 'reliable', 'either')."""
    out: dict[str, tuple[list[str], str]] = {}
    for bag in BAGS:
        flipped = bag.startswith('flip')
        typed = bag in TYPED
        out[f'info {bag}'] = (['info', f'{{R}}/{bag}'], 'either' if flipped else 'ok')
        out[f'analyze {bag}'] = (['analyze', f'{{R}}/{bag}', '--out', f'{{R}}/a_{bag}', '--no-progress'],
                                 'either' if flipped or typed else 'ok')
        est = 'unreliable' if bag in INPUT_DAMAGE else 'reliable' if bag in CHANGED or bag == 'good' else 'either'
        out[f'estimate {bag}'] = (['estimate', f'{{R}}/{bag}', '--csv', f'{{R}}/e_{bag}.csv', '--no-progress'], est)
        if flipped or typed:
            out[f'play {bag}'] = (['play', f'{{R}}/{bag}', '--rate', '1000', '--quiet'], 'error')
    return out


CASES = _cases()


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp('attack_bags')
    good = sim_bag(root / 'good', duration_s=3.0)
    for name, change in CHANGED.items():
        sim_bag(root / name, change, duration_s=3.0)
    for name, how in REWRITTEN.items():
        rewritten(good, root / name, **how)
    for i, (count, tail, seed) in enumerate(FLIPS):
        flip_tail(good, root / f'flip{i}', count, tail, seed)
    inputs = [root / b for b in BAGS]
    before = digest(inputs)
    cases = {name: [a.replace('{R}', str(root)) for a in argv] for name, (argv, _) in CASES.items()}
    env = ros_env(free_domain(), MPLBACKEND='Agg', PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')]))
    results = run_cases(cases, root, env, limit_s=60.0)
    yield {'root': root, 'results': results, 'before': before, 'after': digest(inputs)}


def _unreliable_column(path: Path) -> set[str]:
    with open(path, newline='') as fh:
        return {row['unreliable'] for row in csv.DictReader(fh)}


@pytest.mark.timeout(900)
@pytest.mark.parametrize('name', list(CASES))
def test_bag_attack(world, name):
    argv, expect = CASES[name]
    res = world['results'].get(name)
    assert res is not None, f'{name}: no result (the driver died before it)'
    assert res['code'] not in ('hang', 'traceback'), f'{name}: {res["code"]}\n{res["stderr"][-2000:]}'
    assert 'Traceback' not in res['stderr'] + res['stdout']
    if res['code'] != 0 or expect == 'error':
        assert expect in ('error', 'either'), f'{name}: exit {res["code"]}: {res["stderr"][-800:]}'
        assert one_line_error(res), f'{name}: exit {res["code"]}\n{res["stderr"][-1500:]}'
    root = world['root']
    bag = argv[1].split('/')[-1]
    if res['code'] == 0 and argv[0] == 'estimate':
        column = _unreliable_column(root / f'e_{bag}.csv')
        if expect == 'unreliable':
            assert 'the estimate is unreliable' in res['stdout'] and 'UNRELIABLE' in res['stdout'], res['stdout']
            assert column == {'true'}
        elif expect == 'reliable':
            assert 'unreliable' not in res['stdout'] and column == {'false'}, res['stdout']
    if res['code'] == 0 and argv[0] == 'analyze':
        metrics = json.loads((root / f'a_{bag}' / 'metrics.json').read_text())  # strict JSON: no NaN written
        entry = metrics['bags'][0]
        assert bool(entry['unreliable']) == (bag in INPUT_DAMAGE), entry['unreliable']
        if bag in CHANGED:
            assert entry['dropped'] and 'dropped' in res['stdout'], res['stdout']
    if bag.startswith('log_times') and res['code'] == 0 and argv[0] != 'info':
        assert 'log times do not follow the header stamps' in res['stdout'], res['stdout']
    assert world['after'] == world['before'], 'an input bag changed'
