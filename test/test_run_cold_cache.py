"""A first start after an install: `evarobot run --processes separate` with an empty kernel cache.

It used to fail: the node processes compiled their kernels for a minute or more before they were on the
graph, past the start-up wait of then 30 s ("the node processes did not discover each other within 30 s").
"""

from __future__ import annotations

from dds_domains import free_domain

import json
import subprocess
import sys
from pathlib import Path

import pytest

from test_nodes_harness import dds_env

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']


def test_a_first_start_compiles_before_the_node_processes_and_then_runs(tmp_path: Path) -> None:
    """Empty cache: one line says it compiles, and the run ends with every step; the second start, on the
    filled cache, says nothing of it."""
    from evarobot_lowlevel._jit import ENABLED

    if not ENABLED:
        pytest.skip('numba is off: nothing is compiled')
    env = dds_env(free_domain())
    env['NUMBA_CACHE_DIR'] = str(tmp_path / 'numba')  # this version's cache, empty
    for start in ('first', 'second'):
        out = tmp_path / f'{start}.json'
        cmd = [*EVAROBOT, 'run', '--processes', 'separate', '--duration', '1', '--quiet', '--json', str(out)]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr
        said = 'compiling kernels for the first run' in proc.stderr
        assert said == (start == 'first'), proc.stderr
        assert json.loads(out.read_text())['robots'][0]['steps'] == 1000
    assert any((tmp_path / 'numba').rglob('*.nbi'))
