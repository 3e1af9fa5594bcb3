"""ChunkedBagWriter and `evarobot recover`: a recorder killed with SIGKILL loses at most the last second."""

from __future__ import annotations

from dds_domains import free_domain

import os
import shutil
import signal
import struct
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.bag.chunked import ChunkedBagWriter, contract_topics
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.bag.recover import recover_bag
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.errors import BagError

from conftest import PYTHON, ROOT, ros_env, wait_for_partial  # noqa: E402

PY = PYTHON
ENV = ros_env(free_domain(keep=True))

# A recorder stand-in: 1 kHz of Float64 messages carrying their sequence number, stamped with wall time.
RECORDER = """
import struct, sys, time
from evarobot_lowlevel.bag.chunked import ChunkedBagWriter, contract_topics
writer = ChunkedBagWriter.open_bag(sys.argv[1], sys.argv[2], contract_topics(['/estimator/payload_mass']))
print('recording', flush=True)
i = 0
try:
    while True:
        writer.write('/estimator/payload_mass', time.time_ns(), b'\\x00\\x01\\x00\\x00' + struct.pack('<d', i))
        i += 1
        time.sleep(0.001)
except KeyboardInterrupt:
    writer.close()
    print(i, flush=True)
"""


def float64s(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = read_bag(path, ['/estimator/payload_mass']).topics['/estimator/payload_mass']
    return data.t_ns, data.cols['data']


def start_recorder(path: Path, storage: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen([PY, '-c', RECORDER, str(path), storage], cwd=ROOT, env=ENV, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().strip() == 'recording', proc.stderr.read()
    return proc


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkill_loses_at_most_a_quarter_second(tmp_path, storage):
    path = tmp_path / 'live'
    proc = start_recorder(path, storage)
    time.sleep(3.3)
    killed_ns = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert len([p for p in path.iterdir() if p.suffix in ('.mcap', '.db3')]) == 1  # one storage file
    report = recover_bag(path)
    assert report.messages > 0
    t_ns, seq = float64s(path)
    np.testing.assert_array_equal(seq, np.arange(len(seq)))  # nothing missing before the loss
    assert (killed_ns - t_ns[-1]) / 1e9 <= 0.25 + 0.15  # lost at most the open chunk (+ scheduling slack)
    assert len(seq) > 1000


def test_sigint_closes_a_complete_bag(tmp_path):
    path = tmp_path / 'live'
    proc = start_recorder(path, 'mcap')
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    written = int(out.strip())
    _, seq = float64s(path)  # readable without recovery
    np.testing.assert_array_equal(seq, np.arange(written))
    assert not any(p.name.startswith('.split-') for p in path.iterdir())


def test_chunked_writer_one_file_split_only_on_max_duration(tmp_path):
    for max_s, files in ((0.0, 1), (1.0, 5)):
        path = tmp_path / f'bag{max_s}'
        with ChunkedBagWriter(path, 'mcap', contract_topics(['/estimator/payload_mass']), max_duration_s=max_s) as w:
            for i in range(50):
                w.write('/estimator/payload_mass', i * 100_000_000, b'\x00\x01\x00\x00' + struct.pack('<d', i))
            with pytest.raises(BagError, match='not declared'):
                w.write('/nope', 0, b'')
        assert len(list(path.glob('*.mcap'))) == files
        _, seq = float64s(path)
        np.testing.assert_array_equal(seq, np.arange(50))


def test_chunked_writer_refuses_existing(tmp_path):
    path = tmp_path / 'bag'
    with ChunkedBagWriter(path, 'mcap', contract_topics(['/estimator/payload_mass'])) as w:
        w.write('/estimator/payload_mass', 1, b'\x00\x01\x00\x00' + struct.pack('<d', 0))
    with pytest.raises(BagError, match='exists'):
        ChunkedBagWriter(path, 'mcap', contract_topics()).open()


def test_recover_truncated_single_mcap(tmp_path):
    path = tmp_path / 'bag'
    log = synthetic_log(12.0)
    write_sim_bag(path, log)
    mcap = next(path.glob('*.mcap'))
    os.truncate(mcap, int(mcap.stat().st_size * 0.6))
    (path / 'metadata.yaml').unlink()
    res = subprocess.run([PY, '-m', 'evarobot_lowlevel', 'recover', str(path)], cwd=ROOT, env=ENV,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert 'reindexed' in res.stdout and 'lost' in res.stdout
    bag = read_bag(path)
    js = bag.topics['/joint_states']
    assert 1000 < js.count < len(log.time_s)
    np.testing.assert_array_equal(js.cols['velocity'], log.joint_vel_rad_s[: js.count])
    assert (path / f'{mcap.name}.damaged').exists()


def test_recover_unreadable_is_one_line_exit_2(tmp_path):
    path = tmp_path / 'bag'
    write_sim_bag(path, synthetic_log(2.0), 'sqlite3')
    db3 = next(path.glob('*.db3'))
    os.truncate(db3, 4096)
    res = subprocess.run([PY, '-m', 'evarobot_lowlevel', 'recover', str(path)], cwd=ROOT, env=ENV,
                         capture_output=True, text=True)
    assert res.returncode == 2 and 'Traceback' not in res.stderr
    assert str(path) in res.stderr and 'no readable messages' in res.stderr
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(BagError, match='no .mcap or .db3'):
        recover_bag(empty)
    shutil.rmtree(empty)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_recover_partial_of_sigkilled_sim_bag(tmp_path, storage):
    """`evarobot sim --bag` killed mid-write leaves BAG.partial-<pid>; `evarobot recover BAG` makes it BAG."""
    path = tmp_path / 'run'
    proc = subprocess.Popen([PY, '-m', 'evarobot_lowlevel', 'sim', '--duration', '120', '--seed', '3',
                             '--storage', storage, '--bag', str(path)], cwd=ROOT, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if not wait_for_partial(tmp_path, 'run', 3_000_000, proc, 120):
        proc.kill()
        pytest.fail(f'writer never got going: {proc.communicate()}')
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert not path.exists() and [p.name for p in tmp_path.iterdir()] == [f'run.partial-{proc.pid}']
    res = subprocess.run([PY, '-m', 'evarobot_lowlevel', 'recover', str(path)], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert f'recovered from run.partial-{proc.pid}' in res.stdout
    assert [p.name for p in tmp_path.iterdir()] == ['run']
    bag = read_bag(path)
    js = bag.topics['/joint_states']
    assert 1000 < js.count < 120_001
    np.testing.assert_array_equal(js.t_ns, np.arange(js.count) * 1_000_000)  # a prefix, nothing missing
    assert bag.topics['/estimator/payload_mass'].count > 0
    again = subprocess.run([PY, '-m', 'evarobot_lowlevel', 'info', str(path)], cwd=ROOT, env=ENV,
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and 'Topic: /joint_states' in again.stdout, again.stderr


def test_recover_refuses_a_partial_still_being_written(tmp_path):
    partial = tmp_path / f'bag.partial-{os.getppid()}'  # a live process (pytest's parent)
    (partial / 'bag').mkdir(parents=True)
    res = subprocess.run([PY, '-m', 'evarobot_lowlevel', 'recover', str(tmp_path / 'bag')], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and 'still being written' in res.stderr and 'Traceback' not in res.stderr
    with pytest.raises(BagError, match='no such bag folder'):
        recover_bag(tmp_path / 'other')
