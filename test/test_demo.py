"""`evarobot demo` end to end (short): bags, figures, metrics; live graph and offline."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from conftest import PYTHON, ROOT, ros_env
from dds_domains import free_domain


@pytest.mark.parametrize(('extra', 'domain', 'live'), [(['--offline'], None, False), ([], None, True)])
def test_demo_writes_bags_figures_and_metrics(tmp_path: Path, extra: list[str], domain: None, live: bool) -> None:
    domain = free_domain()
    out = tmp_path / 'demo'
    done = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'demo', '--out', str(out), '--duration', '2', *extra],
                          capture_output=True, text=True, env=ros_env(domain), cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert set(summary) == {'payload_0kg_robust', 'payload_10kg_robust', 'payload_10kg_paper'}
    assert ('live' in summary['payload_10kg_robust']) is live
    metrics = json.loads((out / 'analysis' / 'metrics.json').read_text())
    assert metrics
    assert len(list((out / 'analysis').glob('*.png'))) >= 6
    for bag in (out / 'bags').iterdir():
        with AnyReader([bag]) as reader:
            topics = {c.topic for c in reader.connections}
        assert {'/joint_states', '/estimator/payload_mass', '/plant/true_inertia'} <= topics, (bag, topics)
    # A second run replaces its own folder; a foreign folder is refused.
    again = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'demo', '--out', str(out), '--duration', '0.5',
                            '--offline'], capture_output=True, text=True, env=ros_env(domain), cwd=ROOT, timeout=300)
    assert again.returncode == 0, again.stderr
    foreign = tmp_path / 'mine'
    foreign.mkdir()
    refused = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'demo', '--out', str(foreign), '--offline'],
                             capture_output=True, text=True, env=ros_env(domain), cwd=ROOT, timeout=60)
    assert refused.returncode == 2 and 'is not a demo folder' in refused.stderr


def test_a_live_case_that_fails_stops_the_other_and_says_which(tmp_path: Path) -> None:
    """The live cases run side by side: the first one failing (a DDS domain Fast DDS refuses) ends the demo
    with one line naming it, and the second one's child is stopped, not left running its 30 s."""
    out = tmp_path / 'demo'
    done = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'demo', '--out', str(out), '--duration', '30'],
                          capture_output=True, text=True, env=ros_env(250), cwd=ROOT, timeout=120)
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert lines and 'live run of payload_0kg_robust failed' in lines[-1], done.stderr
    assert 'Traceback' not in done.stderr
    left = subprocess.run(['pgrep', '-f', str(out)], capture_output=True, text=True)
    assert left.stdout.strip() == '', f'a live case still runs: {left.stdout}'
    assert not (out / 'summary.json').exists()
