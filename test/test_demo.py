"""`evarobot demo` end to end (short): bags, figures, metrics; live graph and offline."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from conftest import PYTHON, ROOT, ros_env
from dds_domains import free_domain
from small_disks import tmpfs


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


def _running(out: Path) -> list[str]:
    """Command lines of the processes that write under `out` (the demo's live cases)."""
    found = subprocess.run(['pgrep', '-af', str(out / 'bags')], capture_output=True, text=True)
    return found.stdout.strip().splitlines()


def test_a_live_case_that_cannot_start_stops_the_one_started(tmp_path: Path) -> None:
    """The second live case's process cannot be started (no room for a file in the temp folder, which the
    first case's output files took): one line naming it, exit 2, and the first case's child stopped, not left
    running its 30 s after the demo has ended."""
    out = tmp_path / 'demo'
    with tmpfs(tmp_path / 'tmp', '1m', files=2) as tmp:  # room for the first case's two output files
        done = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'demo', '--out', str(out), '--duration', '30'],
                              capture_output=True, text=True, env=ros_env(free_domain(), TMPDIR=str(tmp)), cwd=ROOT,
                              timeout=150)
        assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and 'live case payload_10kg_robust: cannot start' in lines[0], done.stderr
        assert _running(out) == [], 'the first live case still runs'


def test_a_killed_demo_takes_its_live_cases_with_it(tmp_path: Path) -> None:
    """SIGKILL leaves the demo no chance to stop its children: they end on their own (the parent's death is
    their SIGTERM) and close their bags, readable, instead of running on the graph for the rest of the run."""
    out = tmp_path / 'demo'
    demo = subprocess.Popen([PYTHON, '-m', 'evarobot_lowlevel', 'demo', '--out', str(out), '--duration', '60'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ros_env(free_domain()),
                            cwd=ROOT)
    try:
        deadline = time.monotonic() + 120
        while len(_running(out)) < 2 and demo.poll() is None and time.monotonic() < deadline:
            time.sleep(0.5)
        assert len(_running(out)) == 2, f'the live cases did not start: {demo.stderr.read() if demo.poll() else ""}'
        bags = [out / 'bags' / name for name in ('payload_0kg_robust', 'payload_10kg_robust')]
        while not all(any(b.glob('*.mcap')) for b in bags) and time.monotonic() < deadline:  # recording
            time.sleep(0.5)
        time.sleep(3)
        demo.send_signal(signal.SIGKILL)
        demo.wait(timeout=10)
        gone = time.monotonic() + 20
        while _running(out) and time.monotonic() < gone:
            time.sleep(0.2)
        assert _running(out) == [], 'a live case outlived the killed demo'
    finally:
        if demo.poll() is None:
            demo.kill()
        demo.wait()
        demo.stderr.close()
    for bag in bags:
        with AnyReader([bag]) as reader:
            states = sum(1 for c in reader.connections if c.topic == '/joint_states' for _ in reader.messages([c]))
        assert states > 100, (bag, states)
