"""`sim` and `run` outputs and names: checked before any work, one line and exit 2; --overwrite replaces."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import evarobot
from dds_domains import free_domain


def _one_line_exit_2(res) -> None:
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert len(res.stderr.strip().splitlines()) == 1 and 'Traceback' not in res.stderr, res.stderr


def test_sim_json_file_is_not_overwritten_without_flag(tmp_path: Path) -> None:
    target = tmp_path / 'summary.json'
    target.write_text('keep me')
    res = evarobot('sim', '--duration', '0.5', '--json', target, domain=free_domain())
    _one_line_exit_2(res)
    assert '--json' in res.stderr and 'exists' in res.stderr
    assert target.read_text() == 'keep me'
    res = evarobot('sim', '--duration', '0.5', '--json', target, '--overwrite', domain=free_domain())
    _one_line_exit_2(res)  # not a JSON evarobot wrote: never replaced
    assert 'not made by evarobot' in res.stderr and target.read_text() == 'keep me'
    target.write_text('{"duration_s": 1.0}\n')  # an earlier summary
    res = evarobot('sim', '--duration', '0.5', '--json', target, '--overwrite', domain=free_domain())
    assert res.returncode == 0, res.stderr
    assert json.loads(target.read_text())['duration_s'] == 0.5


def test_sim_bag_existing_or_unwritable_is_refused(tmp_path: Path) -> None:
    (tmp_path / 'bag').mkdir()
    _one_line_exit_2(evarobot('sim', '--duration', '0.5', '--bag', tmp_path / 'bag', domain=free_domain()))
    _one_line_exit_2(evarobot('sim', '--duration', '0.5', '--bag', tmp_path / 'no' / 'bag', domain=free_domain()))
    _one_line_exit_2(evarobot('sim', '--duration', '0.5', '--bag', '', domain=free_domain()))


def test_run_refuses_bad_namespace_and_json_target_before_the_run(tmp_path: Path) -> None:
    res = evarobot('run', '--duration', '1', '--namespace', 'bad ns!', domain=free_domain())
    _one_line_exit_2(res)
    assert '--namespace' in res.stderr
    res = evarobot('run', '--duration', '1', '--json', tmp_path / 'missing' / 'run.json', domain=free_domain())
    _one_line_exit_2(res)
    assert '--json' in res.stderr
    _one_line_exit_2(evarobot('run', '--duration', '1', '--clock-every', '0', domain=free_domain()))
