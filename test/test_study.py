"""`evarobot study` on Dask: a real scheduler and workers on localhost, a worker killed mid-study,
resumability, results independent of workers and chunk size, one-line errors for bad study files."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import PYTHON, ROOT, ros_env
from dask_cluster import Cluster
from dds_domains import free_domain

pytest.importorskip('distributed')
pq = pytest.importorskip('pyarrow.parquet')

from evarobot_lowlevel.cli import main  # noqa: E402
from evarobot_lowlevel.study.chunks import make_chunks, run_chunk  # noqa: E402
from evarobot_lowlevel.study.spec import load_study  # noqa: E402

# 2 cases x 2 payloads x 12 seeds = 48 runs of 20 s; 24 chunks of 2 runs
STUDY = """
name: test study
duration_s: 20
base: {estimator.mode: robust}
cases:
  "default": {}
  "std 0.1 N·m": {disturbance.std_nm: 0.1}
payloads: [0.0, 8.0]
seeds: {start: 3, count: 12}
chunk_size: 2
metrics:
  - final_payload_error_kg
  - {kind: within_share, tol_kg: 0.5, from_s: 10}
  - {kind: all_within, tol_kg: 1.0, from_s: 10}
  - tracking_rms_mm
  - saturated_share
"""


def _spec(tmp_path: Path, text: str = STUDY, name: str = 'study.yaml') -> Path:
    path = tmp_path / name
    path.write_text(text, encoding='utf8')
    return path


def _evarobot(*args: object, env: dict[str, str], timeout: float = 200.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _table(out: Path):
    return pq.read_table(out / 'results.parquet')


@pytest.mark.timeout(120)
def test_a_run_does_not_depend_on_its_chunk(tmp_path: Path) -> None:
    """The same seeds in one chunk of 4 or in chunks of 1 and 3 give the same bits, in any thread count."""
    study = load_study(_spec(tmp_path, STUDY.replace('duration_s: 20', 'duration_s: 11')))
    whole = make_chunks(study, chunk_size=4)[0]
    ones = make_chunks(study, chunk_size=1)[:4]
    rows_whole = run_chunk(whole.definition, threads=2)
    rows_ones = np.vstack([run_chunk(c.definition, threads=1) for c in ones])
    assert rows_whole[:, 0].tolist() == [3, 4, 5, 6]
    assert rows_whole.tobytes() == rows_ones.tobytes()
    assert len({c.key for c in make_chunks(study)}) == 24  # every chunk its own part file name
    assert np.all(np.isfinite(rows_whole))


@pytest.mark.timeout(400)
def test_cluster_with_a_killed_worker_equals_one_local_worker(tmp_path: Path) -> None:
    """Scheduler + 2 workers, one SIGKILLed mid-study: the study completes, equal to a 1-worker LocalCluster
    with another chunk size; a rerun computes nothing; a study stopped half-way resumes."""
    spec = _spec(tmp_path)
    env = ros_env(free_domain())
    cluster = Cluster(tmp_path, env)
    out = tmp_path / 'cluster'
    try:
        address = cluster.start(2)
        proc = subprocess.Popen([PYTHON, '-m', 'evarobot_lowlevel', 'study', str(spec), '--out', str(out),
                                 '--scheduler', address], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 150
        while time.monotonic() < deadline and proc.poll() is None and not list((out / 'parts').glob('*.parquet')):
            time.sleep(0.01)
        parts_at_kill = len(list((out / 'parts').glob('*.parquet')))
        cluster.workers[0].send_signal(signal.SIGKILL)
        cluster.workers[0].wait(timeout=10)
        stdout, stderr = proc.communicate(timeout=200)
        assert proc.returncode == 0, stderr
        assert 1 <= parts_at_kill < 24, f'the worker was not killed mid-study ({parts_at_kill} parts done)'
        assert 'study: [' in stderr and '48/48 runs' in stderr  # the progress line
        assert '24 computed' in stdout
    finally:
        cluster.stop()
    table = _table(out)
    assert table.num_rows == 48
    assert table.column('run').to_pylist() == list(range(48))
    assert table.column('seed').to_pylist()[:12] == list(range(3, 15))

    local = tmp_path / 'local'
    assert main(['study', str(spec), '--out', str(local), '--workers', '1', '--chunk-size', '5', '--quiet']) == 0
    assert _table(local).equals(table)  # bit for bit: other workers, other chunks, a worker lost
    summary = (local / 'summary.md').read_text()
    assert summary == (out / 'summary.md').read_text()
    assert summary.count('\n| ') == 4 + 1  # header + one row per case x payload
    assert '| std 0.1 N·m | 8 | 12 |' in summary

    # a rerun computes nothing (and needs no cluster)
    again = _evarobot('study', spec, '--out', out, '--scheduler', 'tcp://127.0.0.1:9', env=env)
    assert again.returncode == 0, again.stderr
    assert '0 computed, 24 done before' in again.stdout
    assert _table(out).equals(table)

    # a study stopped half-way (parts removed) computes only what is missing
    parts = sorted((out / 'parts').glob('*.parquet'))
    for part in parts[::3]:
        part.unlink()
    parts[1].write_bytes(b'not parquet')  # a damaged part is recomputed
    resumed = _evarobot('study', spec, '--out', out, '--workers', '1', env=env)
    assert resumed.returncode == 0, resumed.stderr
    assert f'{len(parts[::3]) + 1} computed' in resumed.stdout
    assert _table(out).equals(table)


BAD = [
    ('cases: [', 'not valid YAML'),
    ('- 1\n- 2', 'expected a mapping'),
    (STUDY.replace('chunk_size: 2', 'chunk_size: 0'), 'chunk_size: must be a whole number'),
    (STUDY.replace('duration_s: 20', 'duration: 20'), "unknown key 'duration'"),
    (STUDY.replace('duration_s: 20\n', ''), 'missing duration_s:'),
    (STUDY.replace('{disturbance.std_nm: 0.1}', '{disturbance.std: 0.1}'), "unknown parameter 'disturbance.std'"),
    (STUDY.replace('{disturbance.std_nm: 0.1}', '{disturbance.std_nm: -1}'), 'cases.std 0.1 N·m: '),
    (STUDY.replace('{disturbance.std_nm: 0.1}', '{disturbance.seed: 1}'), "set by the study's seeds:"),
    (STUDY.replace('payloads: [0.0, 8.0]', 'payloads: [0.0, 80.0]'), 'payloads[1]: must be a number in [0, 50]'),
    (STUDY.replace('payloads: [0.0, 8.0]', 'payloads: []'), 'payloads: expected a non-empty list'),
    (STUDY.replace('{start: 3, count: 12}', '[1, 1]'), 'a seed is listed twice'),
    (STUDY.replace('{start: 3, count: 12}', '[1.5]'), 'seeds[0]: must be a whole number'),
    (STUDY.replace('  "default": {}\n', '  "default": {}\n  "default": {}\n'), "duplicate key 'default'"),
    (STUDY.replace('tracking_rms_mm', 'tracking_rms'), "unknown metric kind 'tracking_rms'"),
    (STUDY.replace('tol_kg: 0.5, ', ''), 'within_share needs tol_kg'),
    (STUDY.replace('from_s: 10}\n  - {kind: all', 'from_s: 10, when: 3}\n  - {kind: all'), "unknown key 'when'"),
    (STUDY.replace('saturated_share', '{kind: saturated_share, summary: [average]}'), 'summary must be a list'),
    (STUDY.replace('saturated_share', 'tracking_rms_mm'), 'two metrics have the same name'),
    (STUDY.replace("base: {estimator.mode: robust}", "base: {estimator.mode: [robust]}"), 'got a list'),
    (STUDY.replace('duration_s: 20', 'duration_s: 10'), 'from_s 10 s is not before the end of the runs'),
    (b'\xff\xfe', 'not a text file'),
]


@pytest.mark.timeout(60)
@pytest.mark.parametrize('text,message', BAD, ids=[str(i) for i in range(len(BAD))])
def test_bad_study_file_is_one_line_and_exit_2(tmp_path: Path, capsys, text, message) -> None:
    """Every mistake in a study file is one line naming the file, exit 2, and nothing written."""
    path = tmp_path / 'bad.yaml'
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding='utf8')
    assert main(['study', str(path), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith(f'evarobot study: error: {path}: '), err
    assert message in err, err
    assert not (tmp_path / 'out').exists()


@pytest.mark.timeout(120)
def test_cli_errors_as_a_user_sees_them(tmp_path: Path) -> None:
    """A missing file, a folder of other files, a bad scheduler address: one line, exit 2, no traceback."""
    env = ros_env(free_domain())
    spec = _spec(tmp_path)
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'notes.txt').write_text('mine')
    cases = [
        (('study', tmp_path / 'missing.yaml', '--out', tmp_path / 'o1'), 'cannot read study file'),
        (('study', spec, '--out', other), 'holds files no study wrote (notes.txt)'),
        (('study', spec, '--out', tmp_path / 'o2', '--scheduler', 'localhost'), 'expected an address'),
        (('study', spec, '--out', tmp_path / 'o3', '--scheduler', 'tcp://127.0.0.1:1', '--workers', '2'),
         '--workers is for the embedded cluster'),
        (('study', spec, '--out', tmp_path / 'o4', '--workers', '0'), 'must be in [1, 4096]'),
    ]
    for args, message in cases:
        done = _evarobot(*args, env=env, timeout=60)
        assert done.returncode == 2, (args, done.stderr)
        assert done.stderr.count('\n') == 1 and message in done.stderr, (args, done.stderr)
    assert (other / 'notes.txt').read_text() == 'mine' and len(list(other.iterdir())) == 1
    # no scheduler there: one line, exit 2, within the connect timeout
    done = _evarobot('study', spec, '--out', tmp_path / 'o5', '--scheduler', 'tcp://127.0.0.1:9', env=env, timeout=90)
    assert done.returncode == 2 and done.stderr.count('\n') == 1 and 'cannot connect' in done.stderr, done.stderr
