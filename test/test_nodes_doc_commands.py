"""The node-starting commands of docs/conventions.md ("Starting nodes without ros2cli"), run as written.

The shell block runs in bash in a folder holding the source tree's `config/` (the block's `P`), with the
console scripts on PATH; only its ROS_DOMAIN_ID is the test's own free domain. While it runs, the
rclpy parameter snippet of the same section changes the payload.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dds_domains import free_domain
from evarobot_lowlevel.bag.reader import read_bag

ROOT = Path(__file__).resolve().parents[1]
SECTION = (ROOT / 'docs' / 'conventions.md').read_text().split('## Starting nodes without ros2cli', 1)[1]


def _shell_block() -> str:
    """The section's first indented block, dedented."""
    lines, started = [], False
    for line in SECTION.splitlines():
        if line.startswith('    '):
            lines.append(line[4:])
            started = True
        elif started:
            break
    return '\n'.join(lines) + '\n'


def _python_block() -> str:
    return re.search(r'```python\n(.*?)```', SECTION, re.S).group(1)


@pytest.mark.timeout(300)
def test_the_documented_commands_start_the_graph_record_it_and_set_a_parameter(tmp_path: Path) -> None:
    domain = free_domain()
    shell = _shell_block()
    assert 'ROS_DOMAIN_ID=42' in shell and 'plant_node' in shell
    shell = shell.replace('ROS_DOMAIN_ID=42', f'ROS_DOMAIN_ID={domain}')
    (tmp_path / 'config').symlink_to(ROOT / 'config')
    env = dict(os.environ, PATH=f'{Path(sys.executable).parent}:{os.environ["PATH"]}')
    env.pop('ROS_DOMAIN_ID', None)
    log = tmp_path / 'graph.log'
    with open(log, 'w') as out:
        graph = subprocess.Popen(['bash', '-c', shell], cwd=tmp_path, env=env, stdout=out,
                                 stderr=subprocess.STDOUT, start_new_session=True)
    try:
        end = time.monotonic() + 120
        # The parameter is set once the plant runs, so the bag records the change (set before step 0, the
        # payload would be 5 kg from the start: a CI run did that while the plant waited for its readers).
        while 'started in lockstep' not in log.read_text() and time.monotonic() < end:
            assert graph.poll() is None, log.read_text()
            time.sleep(0.2)
        setter = subprocess.run([sys.executable, '-c', _python_block()], env=dict(
            env, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'),
            capture_output=True, text=True, timeout=60)
        assert setter.returncode == 0 and 'successful=True' in setter.stdout, setter.stdout + setter.stderr
        assert graph.wait(timeout=200) == 0, log.read_text()[-3000:]
    finally:
        try:
            os.killpg(graph.pid, signal.SIGTERM)  # the nodes the block started in the background
        except ProcessLookupError:
            pass
    text = log.read_text()
    assert 'scenario finished: 30000 steps' in text and 'exiting (at_end: exit)' in text, text[-3000:]
    bag = read_bag(tmp_path / 'run1')
    assert bag.counts['/odom'] >= 490 and bag.counts['/tf'] == bag.counts['/odom'], bag.counts
    assert bag.counts['/estimator/inertia'] > 0
    true_kg = bag.topics['/plant/true_inertia'].cols['m']
    assert true_kg[-1] == pytest.approx(true_kg[0] + 5.0)  # the snippet's payload.mass_kg 5.0, from 0
