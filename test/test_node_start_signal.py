"""Ctrl-C while a node is still building (a fresh install compiles its kernels there) ends it at once."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ros_env
from dds_domains import free_domain

ROOT = Path(__file__).resolve().parents[1]
BAD_OUTPUT = ('Traceback', 'RCLError', 'Exception ignored')


def test_sigint_during_the_estimator_nodes_first_compile_exits_at_once(tmp_path: Path) -> None:
    pytest.importorskip('numba')
    cache = tmp_path / 'numba'  # empty: the node compiles robust_update while building (about a minute cold)
    cache.mkdir()
    env = ros_env(free_domain(), NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    env.pop('EVAROBOT_NO_NUMBA', None)
    log = tmp_path / 'estimator.log'
    with log.open('w') as out:
        proc = subprocess.Popen([sys.executable, '-m', 'evarobot_lowlevel.nodes', 'estimator_node'], cwd=tmp_path,
                                env=env, stdout=out, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 120
        while not any(cache.rglob('*.nbi')):  # the first kernels are compiled: imports are done, the build runs
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()[-2000:]
            time.sleep(0.2)
        time.sleep(1.0)
        assert proc.poll() is None, log.read_text()[-2000:]
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=60)
        waited_s = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert code == 0, (code, text[-2000:])
    assert waited_s < 10.0, f'{waited_s:.1f} s from SIGINT to exit: the build did not answer'
    assert not any(bad in text for bad in BAD_OUTPUT), text[-2000:]
    # The compile was cut short: robust_update's own cache entry was never written.
    assert not [p for p in cache.rglob('*.nbi') if 'robust_update' in p.name], sorted(p.name for p in cache.rglob('*'))
