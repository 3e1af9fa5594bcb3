"""The same flags in `evarobot sim` and `evarobot run` (commands/common.py): --set, --json [FILE], --bag,
--storage, --trajectory none; bad values are one line and exit code 2."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT

SHARED = ('--payload', '--duration', '--seed', '--trajectory', '--params', '--set', '--bag', '--storage', '--json')


def _evarobot(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


def test_sim_and_run_take_the_same_flags() -> None:
    from evarobot_lowlevel.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    for command in ('sim', 'run'):
        flags = {s for a in sub[command]._actions for s in a.option_strings}
        assert set(SHARED) <= flags, (command, set(SHARED) - flags)
    trajectory = {command: next(a for a in sub[command]._actions if '--trajectory' in a.option_strings).choices
                  for command in ('sim', 'run')}
    assert trajectory['sim'] == trajectory['run'] and 'none' in trajectory['run']


def test_sim_set_and_json_to_stdout_or_file(tmp_path: Path) -> None:
    out = _evarobot('sim', '--duration', '0.2', '--set', 'payload.mass_kg=7', '--json')
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)['payload_true_kg'] == 7.0  # only JSON on stdout
    target = tmp_path / 'summary.json'
    out = _evarobot('sim', '--duration', '0.2', '--json', target)
    assert out.returncode == 0 and json.loads(target.read_text())['duration_s'] == 0.2
    assert 'simulated' in out.stdout  # with a file, the text summary is printed as well


def test_sim_trajectory_none_stays_at_rest() -> None:
    out = _evarobot('sim', '--duration', '1', '--trajectory', 'none', '--noise-std', '0', '--json')
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary['final_pose'][:2] == [1.0, 1.0] and summary['peak_voltage_v'] == 0.0


def test_bad_set_items_are_one_line_and_exit_2() -> None:
    for item, needle in (('payload.mass_kg', 'expected NAME=VALUE'), ('payload.mass_kg=500', 'payload.mass_kg'),
                         ('no.such_param=1', 'no.such_param')):
        out = _evarobot('sim', '--duration', '0.2', '--set', item)
        assert out.returncode == 2, (item, out.stderr)
        assert needle in out.stderr and len(out.stderr.strip().splitlines()) == 1, (item, out.stderr)


@pytest.mark.timeout(60)
def test_help_opens_with_one_sentence_saying_what_the_tool_is() -> None:
    out = _evarobot('--help', timeout=60)
    assert out.returncode == 0, out.stderr
    paragraphs = out.stdout.split('\n\n')
    assert paragraphs[0].startswith('usage: evarobot')
    first = ' '.join(paragraphs[1].split())  # argparse wraps the description
    assert first.startswith('evarobot ') and first.endswith('.') and first.count('. ') == 0, first
    assert 'ROS 2' in first and 'payload' in first and 'lazily' not in out.stdout


@pytest.mark.timeout(120)
def test_set_takes_a_deprecated_name_with_one_note() -> None:
    """`--set estimator.change_threshold=0` runs as `--set estimator.robust.change.threshold=0`, with one note."""
    runs = {name: _evarobot('sim', '--duration', '0.2', '--set', f'{name}=0', '--json')
            for name in ('estimator.change_threshold', 'estimator.robust.change.threshold')}
    old, new = runs['estimator.change_threshold'], runs['estimator.robust.change.threshold']
    assert old.returncode == 0 and new.returncode == 0, (old.stderr, new.stderr)
    drop = ('wall_time_s',)
    assert {k: v for k, v in json.loads(old.stdout).items() if k not in drop} == \
        {k: v for k, v in json.loads(new.stdout).items() if k not in drop}
    notes = [line for line in old.stderr.splitlines() if 'deprecated' in line]
    assert notes == ['note: estimator.change_threshold is deprecated, read as estimator.robust.change.threshold']
    assert 'deprecated' not in new.stderr


_IMPORTS = '''
import sys
from evarobot_lowlevel.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as end:
    code = end.code
print('CODE', code, 'NUMBA', 'numba' in sys.modules, 'SIM', 'evarobot_lowlevel.commands.sim' in sys.modules)
'''


@pytest.mark.timeout(60)
def test_only_the_named_command_is_imported() -> None:
    """`evarobot --help` lists every command and `evarobot info` reads its arguments without importing
    another command's module or numba (half a second of a start); `evarobot sim --help` has sim's flags."""
    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([PYTHON, '-c', _IMPORTS, *args], capture_output=True, text=True, timeout=50, cwd=ROOT)

    top = run('--help')
    assert top.stdout.strip().endswith('CODE 0 NUMBA False SIM False'), top.stdout[-300:] + top.stderr
    from evarobot_lowlevel.cli import COMMANDS
    assert all(name in top.stdout for name in COMMANDS)
    info = run('info', str(ROOT / 'no_such_bag'))
    assert 'no such file or folder' in info.stderr and 'CODE 2 NUMBA False SIM False' in info.stdout, info.stdout
    sim = run('sim', '--help')
    assert '--payload' in sim.stdout and 'CODE 0 NUMBA True SIM True' in sim.stdout, sim.stdout[-300:]
    unknown = run('bogus')
    assert "invalid choice: 'bogus'" in unknown.stderr and 'CODE 2' in unknown.stdout, unknown.stderr
