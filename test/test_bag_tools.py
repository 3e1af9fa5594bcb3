"""`evarobot info` and `evarobot analyze` through the real command line, good bags and bad ones."""

from __future__ import annotations

from dds_domains import free_domain

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.bag.writer import atomic_bag, write_series
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.sim.output import fast as sim_fast

from conftest import evarobot as run_evarobot  # noqa: E402



def evarobot(*args: object) -> subprocess.CompletedProcess[str]:
    """The CLI on this file's DDS domain."""
    return run_evarobot(*args, domain=free_domain(), timeout=120)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    logs = {'empty': synthetic_log(3.0, payload_kg=0.0, seed=1), 'loaded': synthetic_log(3.0, payload_kg=10.0, seed=2)}
    write_sim_bag(root / 'empty', logs['empty'], 'mcap')
    write_sim_bag(root / 'loaded', logs['loaded'], 'sqlite3')
    return root, logs


def test_info(bags):
    root, logs = bags
    res = evarobot('info', root / 'loaded')
    assert res.returncode == 0, res.stderr
    assert 'Storage id:        sqlite3' in res.stdout
    assert 'Duration:          3.000000000s' in res.stdout
    line = next(x for x in res.stdout.splitlines() if '/joint_states' in x)
    assert 'sensor_msgs/msg/JointState' in line and 'Count:    3001' in line and '1000.00 Hz' in line
    assert sum('Topic: ' in x for x in res.stdout.splitlines()) == len(contract.SIM_BAG)


def test_analyze_one_bag(bags, tmp_path):
    root, logs = bags
    log = logs['loaded']
    res = evarobot('analyze', root / 'loaded', '--out', tmp_path / 'out')
    assert res.returncode == 0, res.stderr
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())['bags'][0]
    rows = np.arange(0, len(log.time_s), 20)
    err = np.hypot(*(log.true_state[rows, :2] - log.ref_pose[rows, :2]).T)
    assert metrics['tracking']['source'] == '/ground_truth'
    assert metrics['tracking']['rms_m'] == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-9)
    assert metrics['tracking']['max_m'] == pytest.approx(err.max(), rel=1e-9)
    sat = np.mean(np.any(np.abs(log.voltage_v) >= 0.999 * 12.0, axis=1))
    assert metrics['voltage']['saturation_share'] == pytest.approx(sat)
    payload = metrics['estimates']['payload_kg']
    assert payload['final'] == pytest.approx(log.estimates.payload_kg[-1])
    assert payload['truth'] == pytest.approx(10.0)
    est = log.estimates
    outside = np.flatnonzero(np.abs(est.payload_kg - 10.0) > 0.5)
    assert payload['convergence_time_s'] == pytest.approx(est.time_s[outside[-1] + 1])
    assert metrics['estimates']['inertia_with_d_kg_m2']['truth'] == pytest.approx(log.true_inertia[0].inertia_kg_m2)
    assert metrics['estimates']['d_m']['truth'] == pytest.approx(-log.true_inertia[0].com_x_m)
    assert metrics['topics']['/joint_states']['count'] == 3001
    assert metrics['topics']['/joint_states']['rate_hz'] == pytest.approx(1000.0)
    assert metrics['topics']['/joint_states']['gaps'] == 0
    assert metrics['missing_topics'] == []
    for name in ('prediction_error', 'payload', 'inertia', 'path', 'tracking_error', 'voltage'):
        png = tmp_path / 'out' / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name


@pytest.mark.timeout(120)
def test_analyze_no_figures_gives_the_same_metrics_without_matplotlib(bags, tmp_path):
    root, _ = bags
    full = evarobot('analyze', root / 'loaded', '--out', tmp_path / 'full')
    assert full.returncode == 0, full.stderr
    code = ('import sys; from evarobot_lowlevel.cli import main; rc = main(sys.argv[1:]); '
            'print("matplotlib imported:", "matplotlib" in sys.modules); sys.exit(rc)')
    env = dict(os.environ, ROS_DOMAIN_ID=str(free_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    res = subprocess.run([sys.executable, '-c', code, 'analyze', str(root / 'loaded'), '--out', str(tmp_path / 'bare'),
                          '--no-figures'], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert 'matplotlib imported: False' in res.stdout
    assert 'and 0 figures' in res.stdout
    assert sorted(p.name for p in (tmp_path / 'bare').iterdir() if not p.name.startswith('.')) == ['metrics.json']
    with_figs = json.loads((tmp_path / 'full' / 'metrics.json').read_text())
    bare = json.loads((tmp_path / 'bare' / 'metrics.json').read_text())
    assert bare['bags'][0].pop('figures') == [] and with_figs['bags'][0].pop('figures')
    assert bare == with_figs


def test_analyze_two_bags_compares(bags, tmp_path):
    root, _ = bags
    res = evarobot('analyze', root / 'empty', root / 'loaded', '--out', tmp_path / 'cmp')
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / 'cmp' / 'metrics.json').read_text())
    assert [row['label'] for row in summary['comparison']] == ['empty', 'loaded']
    assert summary['comparison'][0]['payload_truth_kg'] == pytest.approx(0.0, abs=1e-9)
    assert summary['comparison'][1]['payload_truth_kg'] == pytest.approx(10.0)
    for name in summary['comparison_figures']:
        assert (tmp_path / 'cmp' / name).stat().st_size > 1000
    assert 'compare_payload.png' in summary['comparison_figures']
    assert (tmp_path / 'cmp' / 'loaded_payload.png').exists()


def test_analyze_partial_bag_says_what_is_missing(bags, tmp_path):
    _, logs = bags
    series = sim_fast.encode(logs['loaded'])
    path = tmp_path / 'partial'
    write_series(path, {k: series[k] for k in ('/joint_states', '/wheel_voltage', '/odom', '/reference/pose')})
    res = evarobot('analyze', path, '--out', tmp_path / 'out')
    assert res.returncode == 0, res.stderr
    metrics = json.loads((tmp_path / 'out' / 'metrics.json').read_text())['bags'][0]
    assert metrics['tracking']['source'] == '/odom'
    assert '/estimator/payload_mass' in metrics['missing_topics']
    assert metrics['estimates'] == {}
    assert 'missing topics' in res.stdout and 'no /plant/true_inertia' in res.stdout
    assert sorted(metrics['figures']) == ['path.png', 'tracking_error.png', 'voltage.png']


READ_WITH_WARNING = ('truncated', 'garbage metadata')


def _bad_bags(root: Path, good: Path) -> dict[str, tuple[Path, str]]:
    """name → (path, text the error must contain)."""
    cases: dict[str, tuple[Path, str]] = {}
    nometa = root / 'nometa'
    shutil.copytree(good, nometa)
    (nometa / 'metadata.yaml').unlink()
    cases['missing metadata'] = (nometa, 'no metadata.yaml')
    trunc = root / 'trunc'
    shutil.copytree(good, trunc)
    mcap = next(trunc.glob('*.mcap'))
    os.truncate(mcap, mcap.stat().st_size // 2)
    cases['truncated'] = (trunc, 'truncated')  # read, with the loss stated
    empty_dir = root / 'emptydir'
    empty_dir.mkdir()
    cases['empty folder'] = (empty_dir, 'no metadata.yaml')
    empty_file = root / 'zero.mcap'
    empty_file.touch()
    cases['empty file'] = (empty_file, 'empty')
    badyaml = root / 'badyaml'
    shutil.copytree(good, badyaml)
    (badyaml / 'metadata.yaml').write_text('rosbag2_bagfile_information: [\n')
    cases['garbage metadata'] = (badyaml, 'metadata.yaml unreadable')  # read, with a warning
    cases['no such bag'] = (root / 'nothere', 'no such file')
    return cases


def test_bad_bags_give_one_line_and_exit_2(bags, tmp_path):
    root, _ = bags
    cases = _bad_bags(tmp_path, root / 'empty')
    wrong = tmp_path / 'wrongtype'
    with atomic_bag(wrong) as writer:
        conn = writer.add_connection('/joint_states', 'std_msgs/msg/Float64', typestore=contract.typestore())
        writer.write(conn, 1, b'\x00\x01\x00\x00' + bytes(8))
    unknown = tmp_path / 'unknowntype'
    with atomic_bag(unknown) as writer:
        conn = writer.add_connection('/joint_states', 'foo_msgs/msg/Bar', msgdef='float64 x', rihs01='RIHS01_' + '0' * 64)
        writer.write(conn, 1, b'\x00\x01\x00\x00' + bytes(8))
    empty_bag = tmp_path / 'nomessages'
    with atomic_bag(empty_bag) as writer:
        writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState', typestore=contract.typestore())
    for command in ('info', 'analyze'):
        todo = dict(cases)
        if command == 'analyze':
            todo['wrong type'] = (wrong, 'has type std_msgs/msg/Float64, expected sensor_msgs/msg/JointState')
            todo['no messages'] = (empty_bag, 'empty')
            todo['unknown type'] = (unknown, 'foo_msgs/msg/Bar')
        for i, (name, (path, text)) in enumerate(todo.items()):
            res = evarobot(command, path, *(['--out', tmp_path / f'o{i}'] if command == 'analyze' else []))
            lines = res.stderr.strip().splitlines()
            if name in READ_WITH_WARNING:
                assert res.returncode == 0 and not res.stderr, (command, name, res.stderr)
                assert text in res.stdout and 'arning' in res.stdout, (command, name, res.stdout)
                continue
            assert res.returncode == 2, (command, name, res.stdout, res.stderr)
            assert len(lines) == 1 and 'Traceback' not in res.stderr, (command, name, res.stderr)
            assert str(path) in lines[0] and text in lines[0], (command, name, lines[0])


def test_figure_envelope_keeps_every_bucket_extreme_and_short_lines_whole() -> None:
    """Long lines are drawn through their min/max envelope: each bucket's extremes survive, in time order."""
    from evarobot_lowlevel.analysis.figures import envelope

    rng = np.random.default_rng(1)
    t = np.arange(10_001) * 1e-3
    y = rng.standard_normal(t.size)
    tt, yy = envelope(t, y, max_points=100)
    assert len(tt) == 100 and np.all(np.diff(tt) > 0)
    edges = np.linspace(0, t.size, 51).astype(int)
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = yy[(tt >= t[lo]) & (tt <= t[hi - 1])]
        assert y[lo:hi].min() in inside and y[lo:hi].max() in inside
    short_t, short_y = envelope(t[:50], y[:50], max_points=100)
    assert np.array_equal(short_t, t[:50])
    assert np.array_equal(short_y, y[:50])
