"""The MCAP writer's CRCs validate with the official `mcap` reader, rosbags reads its files, a bad chunk is
skipped and counted, and the content checks make duplicated, holed or reordered joint_states consistent."""

from __future__ import annotations

import json
import struct
import subprocess
import zlib

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.sim.output import fast as sim_fast
from evarobot_lowlevel.replay.checks import check_bag
from evarobot_lowlevel.bag.mcap_read import scan
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.bag.writer import write_series
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.errors import BagError

from conftest import PYTHON, ROOT  # noqa: E402


def _footer_crc_ok(data: bytes) -> bool:
    foot = len(data) - 8 - 29
    summary_start, _offsets, crc = struct.unpack_from('<QQI', data, foot + 9)
    return crc != 0 and zlib.crc32(data[summary_start:foot + 25]) == crc


def test_one_file_whose_crcs_validate_with_mcap_and_rosbags_reads_it(tmp_path):
    log = synthetic_log(3.0)
    write_sim_bag(tmp_path / 'bag', log)
    files = list((tmp_path / 'bag').glob('*.mcap'))
    assert len(files) == 1
    data = files[0].read_bytes()
    with open(files[0], 'rb') as fh:
        list(StreamReader(fh, validate_crcs=True).records)  # raises on a chunk or data-section CRC mismatch
    with open(files[0], 'rb') as fh:
        records = list(StreamReader(fh, emit_chunks=True).records)
    chunks = [r for r in records if type(r).__name__ == 'Chunk']
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks)
    data_end = next(r for r in records if type(r).__name__ == 'DataEnd')
    assert data_end.data_section_crc != 0
    assert _footer_crc_ok(data)
    # chunks span at most 0.25 s of log time
    assert max(c.message_end_time - c.message_start_time for c in chunks) < 250_000_000
    with open(files[0], 'rb') as fh:
        reader = make_reader(fh, validate_crcs=True)
        n = sum(1 for _ in reader.iter_messages())
        assert n == reader.get_summary().statistics.message_count
    with AnyReader([tmp_path / 'bag'], default_typestore=contract.typestore()) as bag:
        assert sum(1 for _ in bag.messages()) == n


def test_a_bad_chunk_is_skipped_named_and_counted(tmp_path):
    log = synthetic_log(3.0)
    write_sim_bag(tmp_path / 'bag', log)
    file = next((tmp_path / 'bag').glob('*.mcap'))
    good = scan(file)
    data = bytearray(file.read_bytes())
    data[len(data) // 2] ^= 0x10  # one flipped bit inside a chunk
    file.write_bytes(bytes(data))
    found = scan(file)
    assert len(found.losses) == 1
    loss = found.losses[0]
    assert 'CRC mismatch' in loss.what and loss.messages == len(good.messages) - len(found.messages) > 0
    res = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'info', str(tmp_path / 'bag')], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0 and f'{loss.messages} messages lost' in res.stdout, res.stdout + res.stderr


def _series(log):
    return sim_fast.encode(log)


def test_content_checks_dedupe_split_and_reorder(tmp_path):
    log = synthetic_log(4.0)
    series = _series(log)
    t, js = series['/joint_states']
    n = len(t)
    # every message twice, and a 0.5 s hole
    keep = np.ones(n, bool)
    keep[2000:2500] = False
    idx = np.repeat(np.flatnonzero(keep), 2)
    holed = {'/joint_states': (t[idx], js[idx] if isinstance(js, np.ndarray) else [js[i] for i in idx]),
             '/cmd_vel': series['/cmd_vel']}
    write_series(tmp_path / 'dup', holed)
    bag = read_bag(tmp_path / 'dup', ['/joint_states', '/cmd_vel'])
    checked = check_bag(bag, require_wheels=True)
    text = '\n'.join(checked.warnings)
    assert f'{int(keep.sum())} duplicated messages' in text
    assert 'holes longer than 10 sample periods' in text
    assert len(checked.segments) == 2 and checked.segments[0] == (0, 2000)
    assert bag.topics['/joint_states'].count == keep.sum()
    res = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'estimate', str(tmp_path / 'dup'), '--csv',
                          str(tmp_path / 'e.csv'), '--no-progress'], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert 'warning:' in res.stdout and 'restarted' in res.stdout
    res = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'analyze', str(tmp_path / 'dup'), '--out',
                          str(tmp_path / 'a'), '--no-progress'], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    metrics = json.loads((tmp_path / 'a' / 'metrics.json').read_text())['bags'][0]
    assert any('duplicated' in w for w in metrics['warnings'])
    res = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'analyze', str(tmp_path / 'dup'), '--out',
                          str(tmp_path / 'a'), '--no-progress'], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 2 and '--overwrite' in res.stderr


def test_swapped_wheel_names_are_reordered_and_missing_names_refused(tmp_path):
    ts = contract.typestore()
    types = ts.types
    msgs, stamps = [], []
    for k in range(200):
        names = contract.JOINT_NAMES if k % 2 else contract.JOINT_NAMES[::-1]
        vel = [1.0, 2.0] if k % 2 else [2.0, 1.0]
        stamp = types['builtin_interfaces/msg/Time'](sec=0, nanosec=k * 1_000_000)
        msg = types['sensor_msgs/msg/JointState'](header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
                                                  name=list(names), position=np.zeros(2), velocity=np.array(vel),
                                                  effort=np.zeros(2))
        msgs.append(bytes(ts.serialize_cdr(msg, 'sensor_msgs/msg/JointState')))
        stamps.append(k * 1_000_000)
    write_series(tmp_path / 'swap', {'/joint_states': (np.asarray(stamps), msgs)})
    bag = read_bag(tmp_path / 'swap', ['/joint_states'])
    checked = check_bag(bag, require_wheels=True)
    assert any('reordered by name' in w for w in checked.warnings)
    np.testing.assert_array_equal(bag.topics['/joint_states'].cols['velocity'], np.tile([1.0, 2.0], (200, 1)))
    unnamed = [bytes(ts.serialize_cdr(types['sensor_msgs/msg/JointState'](
        header=types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](sec=0, nanosec=k), frame_id=''),
        name=['a', 'b'], position=np.zeros(2), velocity=np.zeros(2), effort=np.zeros(2)), 'sensor_msgs/msg/JointState'))
        for k in range(10)]
    write_series(tmp_path / 'unnamed', {'/joint_states': (np.arange(10), unnamed)})
    with pytest.raises(BagError, match='without the wheel joint names'):
        check_bag(read_bag(tmp_path / 'unnamed', ['/joint_states']), require_wheels=True)
