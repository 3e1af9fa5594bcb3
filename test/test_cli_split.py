"""--max-bag-duration / --max-bag-size on `evarobot run` and `evarobot sim`: split bags that info and analyze read."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import evarobot
from dds_domains import free_domain


def _files(bag: Path) -> list[Path]:
    return sorted(bag.glob('*.mcap'), key=lambda p: int(p.stem.rsplit('_', 1)[1]))


def _read_back(bag: Path, tmp_path: Path, domain: int) -> dict:
    info = evarobot('info', bag, domain=domain)
    assert info.returncode == 0, info.stderr
    assert 'Traceback' not in info.stderr
    out = tmp_path / 'analysis'
    done = evarobot('analyze', bag, '--out', out, '--no-progress', domain=domain, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads((out / 'metrics.json').read_text())


def test_run_splits_by_duration_and_the_bag_reads_whole(tmp_path: Path) -> None:
    domain = free_domain()
    bag = tmp_path / 'live'
    done = evarobot('run', '--duration', '3', '--quiet', '--max-bag-duration', '1', '--bag', bag, '--json',
                    tmp_path / 'run.json', domain=domain, timeout=300)
    assert done.returncode == 0, done.stderr
    files = _files(bag)
    assert len(files) >= 3, files  # 3 s of bag time in 1 s files
    summary = json.loads((tmp_path / 'run.json').read_text())
    recorded = summary['robots'][0]['recorded']
    metrics = _read_back(bag, tmp_path, domain)
    assert metrics  # analyze read every file of the bag
    from evarobot_lowlevel.bag.reader import read_bag

    js = read_bag(bag, ['/joint_states']).topics['/joint_states']
    assert len(js.t_ns) == recorded['/joint_states']  # nothing lost at the splits


def test_sim_splits_by_size(tmp_path: Path) -> None:
    domain = free_domain()
    bag = tmp_path / 'sim'
    done = evarobot('sim', '--duration', '4', '--max-bag-size', '1000000', '--bag', bag, domain=domain)
    assert done.returncode == 0, done.stderr
    files = _files(bag)
    assert len(files) >= 3, files
    assert all(f.stat().st_size < 1_000_000 + 500_000 for f in files)  # one piece (0.25 s) past the limit at most
    from evarobot_lowlevel.bag.reader import read_bag

    js = read_bag(bag, ['/joint_states']).topics['/joint_states']
    assert len(js.t_ns) == 4001
    _read_back(bag, tmp_path, domain)


@pytest.mark.parametrize('args, needle', [
    (['--max-bag-duration', '-1'], '--max-bag-duration'),
    (['--max-bag-duration', 'nan'], '--max-bag-duration'),
    (['--max-bag-size', '1.5'], '--max-bag-size'),
    (['--max-bag-size', '1000000', '--storage', 'sqlite3'], 'only with --storage mcap'),
])
@pytest.mark.parametrize('command', ['sim', 'run'])
def test_bad_split_flags_give_one_line_and_exit_2(tmp_path: Path, command: str, args: list[str], needle: str) -> None:
    done = evarobot(command, '--duration', '1', '--bag', tmp_path / 'b', *args, domain=free_domain())
    assert done.returncode == 2
    assert needle in done.stderr and 'Traceback' not in done.stderr
    assert not (tmp_path / 'b').exists()
