"""`evarobot run` and the other graphs of its DDS domain.

A run on a domain where another graph already has a plant used to crawl at its command timeout per step
(2 s in one process: hours for a 3 s run). A separate run killed by SIGKILL used to leave its node
processes on the graph, where they were that other graph for every later run on the domain.
"""

from __future__ import annotations

from dds_domains import free_domain

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_nodes_harness import Probe, child_processes, dds_env, wait_for_plant_start

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']


@pytest.mark.parametrize('other', ['node', 'publisher'])
@pytest.mark.parametrize('processes', ['one', 'separate'])
def test_a_run_refuses_a_domain_where_another_graph_is(processes: str, other: str) -> None:
    """An outside node named plant, or an outside joint_states publisher: one line naming it, exit 2,
    within a minute (it ran for hours). Found at the start or by the look once a second during the run (the
    start's 0.5 s missed it about once in 10 one-process runs), so the run is long enough for both."""
    from sensor_msgs.msg import JointState

    domain = free_domain()
    probe = Probe(domain)
    outside = probe.rclpy.create_node('plant' if other == 'node' else 'driver', context=probe.context)
    if other == 'publisher':
        outside.create_publisher(JointState, 'joint_states', 10)
    try:
        start = time.monotonic()
        proc = subprocess.run([*EVAROBOT, 'run', '--processes', processes, '--duration', '60', '--quiet'],
                              env=dds_env(domain), capture_output=True, text=True, timeout=300)
        took_s = time.monotonic() - start
    finally:
        outside.destroy_node()
        probe.close()
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if 'another graph' in line]
    assert len(errors) == 1 and f'DDS domain {domain}' in errors[0], proc.stderr
    named = '/plant (a node of that name)' if other == 'node' else '/joint_states (1 more publisher)'
    assert named in errors[0], errors
    assert 'Traceback' not in proc.stderr
    assert took_s < 60.0, took_s


@pytest.mark.parametrize('processes', ['one', 'separate'])
def test_a_graph_that_joins_during_the_run_ends_it_with_the_same_line(processes: str) -> None:
    """An outside joint_states publisher once the plant runs: the run ends within 30 s, exit 2, one line."""
    from sensor_msgs.msg import JointState

    domain = free_domain()
    proc = subprocess.Popen([*EVAROBOT, 'run', '--processes', processes, '--duration', '600'], env=dds_env(domain),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    probe = outside = None
    try:
        wait_for_plant_start(proc)
        probe = Probe(domain)
        outside = probe.rclpy.create_node('driver', context=probe.context)
        outside.create_publisher(JointState, 'joint_states', 10)
        start = time.monotonic()
        rest = proc.communicate(timeout=120)[1]
        took_s = time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if probe is not None:
            outside.destroy_node()
            probe.close()
    assert proc.returncode == 2, rest
    errors = [line for line in rest.splitlines() if 'another graph' in line]
    assert len(errors) == 1 and '/joint_states (1 more publisher)' in errors[0], rest
    assert 'Traceback' not in rest
    assert took_s < 30.0, took_s


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie (an orphan's zombie waits for a reaper that may never come)."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != 'Z'


def test_a_separate_run_killed_takes_its_node_processes_with_it_and_the_bag_is_closed(tmp_path: Path) -> None:
    """SIGKILL to `evarobot run --processes separate`: every node process ends within 30 s (the recorder
    closes its bag, readable afterwards), and the domain is free for the next run."""
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import JointState

    if not sys.platform.startswith('linux'):
        pytest.skip('the parent-death signal is Linux only')
    domain = free_domain()
    bag = tmp_path / 'bag'
    cmd = [*EVAROBOT, 'run', '--processes', 'separate', '--duration', '600', '--bag', str(bag)]
    proc = subprocess.Popen(cmd, env=dds_env(domain), stderr=subprocess.PIPE, text=True)
    probe = Probe(domain)
    published: list[JointState] = []
    probe.node.create_subscription(JointState, 'joint_states', published.append, 100)
    pids: list[int] = []
    try:
        wait_for_plant_start(proc)
        children = child_processes(proc)
        pids = [pid for pid, _ in children]
        assert len(pids) == 5, children  # plant, controller, estimator, trajectory, recorder
        # a second of bag by the plant's count, not the wall's: a loaded CI machine ran 20 steps in 1 s
        assert probe.spin_until(lambda: len(published) >= 1000, 120.0), len(published)
        proc.kill()
        proc.wait()
        end = time.monotonic() + 30.0
        while time.monotonic() < end and any(_alive(p) for p in pids):
            time.sleep(0.2)
        left = [p for p in pids if _alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.stderr.close()
        probe.close()
    assert not left, left
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get('/joint_states', 0) > 100, counts
    after = subprocess.run([*EVAROBOT, 'run', '--duration', '1', '--quiet'], env=dds_env(domain),
                           capture_output=True, text=True, timeout=300)
    assert after.returncode == 0, after.stderr
