"""`evarobot estimate`: re-running the estimator over a bag from `evarobot sim` reproduces its estimates."""

from __future__ import annotations

from dds_domains import free_domain

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.sim.output import fast as sim_fast
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.bag.writer import write_series

from conftest import evarobot as run_evarobot  # noqa: E402

RTOL = 1e-9  # same Estimator kernels, same inputs in the same order: only call-site rounding may differ
EST_TOPICS = ('/estimator/inertia', '/estimator/payload_mass', '/estimator/prediction_error', '/diagnostics')


def evarobot(*args: object) -> subprocess.CompletedProcess[str]:
    """The CLI on this file's DDS domain."""
    return run_evarobot(*args, domain=free_domain(), timeout=300)


@pytest.fixture(scope='module')
def sim_bags(tmp_path_factory):
    """Two 3 s runs of `evarobot sim` (default disturbance, 10 kg): robust and paper mode."""
    root = tmp_path_factory.mktemp('sim')
    for mode in ('robust', 'paper'):
        res = evarobot('sim', '--duration', 3, '--payload', 10, '--estimator', mode, '--bag', root / mode)
        assert res.returncode == 0, res.stderr
    return root


def estimates(path: Path) -> dict[str, dict[str, np.ndarray]]:
    bag = read_bag(path, EST_TOPICS)
    return {name: {'t_ns': bag.topics[name].t_ns, **bag.topics[name].cols} for name in EST_TOPICS}


def raw_messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([path], default_typestore=contract.typestore()) as reader:
        for conn, t_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t_ns, bytes(raw)))
    return out


def assert_same_estimates(ours: Path, recorded: Path) -> None:
    new, old = estimates(ours), estimates(recorded)
    for name in EST_TOPICS:
        np.testing.assert_array_equal(new[name]['t_ns'], old[name]['t_ns'], err_msg=name)
    assert len(old['/estimator/payload_mass']['t_ns']) == 151  # 0, 0.02, ..., 3.0 s
    np.testing.assert_allclose(new['/estimator/payload_mass']['data'], old['/estimator/payload_mass']['data'],
                               rtol=RTOL, atol=1e-12)
    for col in ('m', 'com_x', 'izz'):
        np.testing.assert_allclose(new['/estimator/inertia'][col], old['/estimator/inertia'][col], rtol=RTOL,
                                   atol=1e-12, err_msg=col)
    for col in ('v', 'w'):
        np.testing.assert_allclose(new['/estimator/prediction_error'][col], old['/estimator/prediction_error'][col],
                                   rtol=1e-6, atol=1e-12, err_msg=col)
    for col in ('payload_kg', 'inertia_kg_m2', 'mass_std_kg', 'excitation'):  # printed with 9 digits
        np.testing.assert_allclose(new['/diagnostics'][col], old['/diagnostics'][col], rtol=1e-8, err_msg=col)


@pytest.mark.parametrize('mode', ['robust', 'paper'])
def test_reproduces_recorded_estimates_and_copies_the_rest(sim_bags, tmp_path, mode):
    src, out = sim_bags / mode, tmp_path / 'again'
    res = evarobot('estimate', src, '--out', out)  # mode taken from the bag's /diagnostics
    assert res.returncode == 0, res.stderr
    assert f'{mode} estimator (the bag\'s /diagnostics)' in res.stdout
    assert_same_estimates(out, src)
    before, after = raw_messages(src), raw_messages(out)
    assert set(before) == set(after) == set(contract.SIM_BAG)
    for name in set(contract.SIM_BAG) - set(EST_TOPICS):
        assert after[name] == before[name], name  # copied byte for byte, same times
    with AnyReader([out], default_typestore=contract.typestore()) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos['/clock'][0].depth == 1 and qos['/plant/true_inertia'][0].durability.name == 'TRANSIENT_LOCAL'


def test_other_estimator_gives_other_estimates_and_bag_analyzes(sim_bags, tmp_path):
    src, out = sim_bags / 'robust', tmp_path / 'paper'
    res = evarobot('estimate', src, '--estimator', 'paper', '--forgetting', 0.995, '--out', out)
    assert res.returncode == 0, res.stderr
    new, old = estimates(out), estimates(src)
    assert abs(new['/estimator/payload_mass']['data'][-1] - old['/estimator/payload_mass']['data'][-1]) > 0.1
    assert read_bag(out, ['/diagnostics']).topics['/diagnostics'].meta['mode'] == ['paper'] * 4
    res = evarobot('analyze', out, '--out', tmp_path / 'analysis')
    assert res.returncode == 0, res.stderr
    metrics = json.loads((tmp_path / 'analysis' / 'metrics.json').read_text())['bags'][0]
    assert metrics['estimates']['payload_kg']['final'] == pytest.approx(new['/estimator/payload_mass']['data'][-1])
    assert metrics['estimates']['payload_kg']['truth'] == pytest.approx(10.0)


def test_csv(sim_bags, tmp_path):
    src = sim_bags / 'robust'
    res = evarobot('estimate', src, '--csv', tmp_path / 'est.csv')
    assert res.returncode == 0, res.stderr
    with open(tmp_path / 'est.csv', newline='') as fh:
        rows = list(csv.DictReader(fh))
    old = estimates(src)
    assert len(rows) == 151 and rows[0]['mode'] == 'robust'
    np.testing.assert_array_equal([int(round(float(r['time_s']) * 1e9)) for r in rows],
                                  old['/estimator/payload_mass']['t_ns'])
    np.testing.assert_allclose([float(r['payload_kg']) for r in rows], old['/estimator/payload_mass']['data'],
                               rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose([float(r['inertia_kg_m2']) for r in rows], old['/estimator/inertia']['izz'], rtol=RTOL)
    assert [int(r['samples']) + int(r['rejected']) for r in rows] == list(range(1, 3002, 20))


def test_bad_input_is_one_line_exit_2(sim_bags, tmp_path):
    src = sim_bags / 'robust'
    series = sim_fast.encode(synthetic_log(0.2))
    write_series(tmp_path / 'nojs', {'/cmd_vel': series['/cmd_vel']})
    taken = tmp_path / 'taken'
    taken.mkdir()
    cases = {
        'no such bag': ((tmp_path / 'nothere',), 'no such file'),
        'no joint_states': ((tmp_path / 'nojs', '--csv', tmp_path / 'x.csv'), 'no /joint_states'),
        'forgetting out of range': ((src, '--forgetting', 2, '--csv', tmp_path / 'x.csv'), '--forgetting'),
        'forgetting nan': ((src, '--forgetting', 'nan', '--csv', tmp_path / 'x.csv'), '--forgetting'),
        'output exists': ((src, '--out', taken), 'exists'),
        'csv folder missing': ((src, '--csv', tmp_path / 'no' / 'x.csv'), 'does not exist'),
        'unknown mode': ((src, '--estimator', 'magic'), 'invalid choice'),
        'both outputs': ((src, '--out', tmp_path / 'b', '--csv', tmp_path / 'c.csv'), 'not allowed with'),
    }
    for name, (args, text) in cases.items():
        res = evarobot('estimate', *args)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2, (name, res.stdout, res.stderr)
        assert 'Traceback' not in res.stderr and text in lines[-1], (name, res.stderr)
        if name not in ('unknown mode', 'both outputs'):  # argparse prints usage first
            assert len(lines) == 1, (name, res.stderr)
    assert not (tmp_path / 'x.csv').exists()
