"""Full disk (issue 31): writers stop with one line and leave a recoverable bag; `recover` reads the damaged
file only, changes nothing while the disk has no room and says how much it needs, and recovers once there is.
Each test mounts a small tmpfs (root only; skipped where mounting is not permitted) and unmounts it after."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from attack_bags import digest
from conftest import evarobot
from dds_domains import free_domain
from evarobot_lowlevel.bag.chunked import ChunkedBagWriter, contract_topics
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.bag.recover import recover
from evarobot_lowlevel.errors import BagError, DiskFullError
from small_disks import tmpfs


def _grow(folder: Path, size: str) -> None:
    subprocess.run(['mount', '-o', f'remount,size={size}', str(folder)], check=True)


def _one_line_2(res) -> None:
    assert res.returncode == 2, (res.returncode, res.stdout[-500:], res.stderr[-2000:])
    assert len(res.stderr.strip().splitlines()) == 1 and 'Traceback' not in res.stderr, res.stderr


@pytest.mark.timeout(120)
def test_writer_stops_on_a_full_disk_and_recover_waits_for_room(tmp_path):
    with tmpfs(tmp_path / 'disk', '2m') as disk:
        bag = disk / 'b'
        writer = ChunkedBagWriter(bag, 'mcap', contract_topics(['/estimator/payload_mass']))
        writer.open()
        payload = bytes(4) + bytes(8)
        written = 0
        with pytest.raises(DiskFullError) as err:
            for i in range(10**6):
                writer.write('/estimator/payload_mass', i * 1_000_000, payload)
                written += 1
                if i % 500 == 0:
                    writer.flush()
        assert 'disk full' in str(err.value) and '\n' not in str(err.value)
        with pytest.raises(DiskFullError):  # every later call says the same, nothing more is written
            writer.write('/estimator/payload_mass', 0, payload)
        writer.close()
        before = digest([bag])
        with pytest.raises(BagError, match=r'needs [0-9.]+ MB free on its disk.*nothing was changed'):
            recover(bag)
        assert digest([bag]) == before  # the only copy untouched, nothing beside it
        _grow(disk, '16m')
        report = recover(bag)
        assert report.messages > 0.9 * written and report.originals
        damaged = bag / report.originals['b_0.mcap']
        assert digest([damaged])[str(damaged)] == before[str(bag / 'b_0.mcap')]  # the original, byte for byte
        assert read_bag(bag).counts['/estimator/payload_mass'] == report.messages
        again = recover(bag)  # a second run: nothing renamed onto the original
        assert again.messages == report.messages and damaged.stat().st_size > 0
        assert sorted(p.name for p in bag.iterdir()) == ['b_0.mcap', 'b_0.mcap.damaged', 'metadata.yaml']


@pytest.mark.timeout(300)
def test_sim_bag_on_a_full_disk_is_recovered_once_there_is_room(tmp_path):
    with tmpfs(tmp_path / 'disk', '5m') as disk:
        domain = free_domain()
        res = evarobot('sim', '--duration', '20', '--bag', disk / 'b', domain=domain, timeout=280)
        _one_line_2(res)
        assert 'disk full' in res.stderr and 'evarobot recover' in res.stderr
        partial = list(disk.glob('b.partial-*'))
        assert len(partial) == 1 and not (disk / 'b').exists()
        before = digest([disk])
        res = evarobot('recover', disk / 'b', domain=domain)
        _one_line_2(res)
        assert 'MB free' in res.stderr and 'nothing was changed' in res.stderr
        assert digest([disk]) == before
        _grow(disk, '64m')
        res = evarobot('recover', disk / 'b', domain=domain)
        assert res.returncode == 0, res.stderr
        info = evarobot('info', disk / 'b', domain=domain)
        assert info.returncode == 0 and '/joint_states' in info.stdout, info.stderr
        assert not list(disk.glob('b.partial-*'))


@pytest.mark.timeout(300)
def test_run_bag_on_a_full_disk_stops_in_one_line(tmp_path):
    with tmpfs(tmp_path / 'disk', '3m') as disk:
        domain = free_domain()
        res = evarobot('run', '--duration', '40', '--quiet', '--bag', disk / 'b', domain=domain, timeout=280)
        assert res.returncode == 2 and 'Traceback' not in res.stderr and 'Exception' not in res.stderr, res.stderr
        last = res.stderr.strip().splitlines()[-1]  # the nodes log their start (INFO) before --quiet applies
        assert last.startswith('evarobot run: error:') and 'disk full' in last, res.stderr
        assert (disk / 'b').is_dir()
        before = digest([disk / 'b'])
        _one_line_2(evarobot('recover', disk / 'b', domain=domain))
        assert digest([disk / 'b']) == before
        _grow(disk, '32m')
        res = evarobot('recover', disk / 'b', domain=domain)
        assert res.returncode == 0, res.stderr
        assert int(res.stdout.split(': ')[1].split()[0]) > 1000, res.stdout
