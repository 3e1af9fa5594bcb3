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
