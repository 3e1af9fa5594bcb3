"""`evarobot sim` as a user runs it: real subprocesses, exit codes, one-line errors, no rclpy."""

from __future__ import annotations

import json
import subprocess
import textwrap
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT


def _evarobot(*args: str, env: dict[str, str], timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', *args], capture_output=True, text=True,
                          env=env, timeout=timeout, cwd=ROOT)


def test_sim_prints_summary_json(cli_env: dict[str, str]) -> None:
    out = _evarobot('sim', '--payload', '10', '--duration', '5', '--json', env=cli_env)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary['payload_true_kg'] == 10.0
    assert summary['estimator'] == 'robust'
    assert summary['tracking_rms_m'] < 0.01


@pytest.mark.parametrize(('args', 'needle'), [
    (['--payload', '60'], '--payload: payload.mass_kg = 60.0 is invalid: must be a finite number in [0.0, 50.0]'),
    (['--noise-std', 'nan'], '--noise-std: disturbance.std_nm = nan is invalid'),
    (['--duration', '-1'], '--duration: sim.duration_s = -1.0 is invalid'),
    (['--estimator', 'magic'], "invalid choice: 'magic'"),
    (['--bogus'], 'unrecognized arguments: --bogus'),
])
def test_bad_flags_give_one_line_and_exit_2(cli_env: dict[str, str], args: list[str], needle: str) -> None:
    out = _evarobot('sim', *args, env=cli_env)
    assert out.returncode == 2
    assert needle in out.stderr
    assert 'Traceback' not in out.stderr
    assert len(out.stderr.strip().splitlines()) <= 3  # argparse adds its usage line


@pytest.mark.parametrize(('yaml_body', 'needle'), [
    ('motor:\n  gear_ratio: 0.5', 'motor.gear_ratio = 0.5 is invalid: must be a finite number in [1.0, 1000.0]'),
    ('payload:\n  mass_kg: .nan', 'payload.mass_kg = nan is invalid'),
    ('motor:\n  gear_ration: 14', "unknown parameter 'motor.gear_ration'"),
    ('estimator:\n  mode: fancy', 'estimator.mode = ' + "'fancy' is invalid: must be one of robust|paper"),
])
def test_bad_yaml_gives_one_line_and_exit_2(cli_env: dict[str, str], tmp_path: Path, yaml_body: str,
                                            needle: str) -> None:
    params = tmp_path / 'bad.yaml'
    params.write_text('/**:\n  ros__parameters:\n' + textwrap.indent(yaml_body, '    ') + '\n')
    out = _evarobot('sim', '--params', str(params), '--duration', '1', env=cli_env)
    assert out.returncode == 2
    assert needle in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_sim_does_not_import_rclpy(cli_env: dict[str, str]) -> None:
    code = ('import sys; from evarobot_lowlevel.cli import main; '
            "rc = main(['sim', '--duration', '0.5']); "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'; sys.exit(rc)")
    out = subprocess.run([PYTHON, '-c', code], capture_output=True, text=True, env=cli_env, timeout=120)
    assert out.returncode == 0, out.stderr


def test_plain_python_kernels_match_numba(cli_env: dict[str, str]) -> None:
    args = ['sim', '--payload', '10', '--duration', '0.5', '--json']
    fast = json.loads(_evarobot(*args, env=cli_env).stdout)
    slow_env = dict(cli_env, EVAROBOT_NO_NUMBA='1')
    slow = json.loads(_evarobot(*args, env=slow_env, timeout=300).stdout)
    for key in ('payload_est_kg', 'inertia_est_kg_m2', 'tracking_rms_m', 'peak_voltage_v'):
        assert slow[key] == pytest.approx(fast[key], rel=1e-9, abs=1e-12), key


def test_sigint_during_sim_bag_leaves_a_readable_bag_or_none(cli_env: dict[str, str], tmp_path: Path) -> None:
    import signal
    import time

    from rosbags.highlevel import AnyReader

    bag = tmp_path / 'run'
    proc = subprocess.Popen([PYTHON, '-m', 'evarobot_lowlevel', 'sim', '--duration', '120', '--bag', str(bag)],
                            cwd=ROOT, env=cli_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(tmp_path.glob('run.partial-*')):
        time.sleep(0.005)
    assert list(tmp_path.glob('run.partial-*')), 'the writer never started'
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert 'interrupted' in err and 'Traceback' not in err
    assert not list(tmp_path.glob('run.partial-*'))
    if bag.exists():
        with AnyReader([bag]) as reader:
            assert sum(c.msgcount for c in reader.connections) > 0
