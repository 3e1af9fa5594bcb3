"""`evarobot run --processes separate` with a node process stopped (SIGSTOP): it ends, with its summary."""

from __future__ import annotations

from dds_domains import free_domain

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_nodes_harness import child_processes, dds_env, wait_for_plant_start

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']


def _stop_node_once_started(proc: subprocess.Popen, node: str) -> list[int]:
    """Wait for the plant's start line on the run's stderr, SIGSTOP the `node` process; the children's pids."""
    wait_for_plant_start(proc)
    children = child_processes(proc)
    stopped = [pid for pid, args in children if f'{node}_node' in args]
    assert len(stopped) == 1, children
    os.kill(stopped[0], signal.SIGSTOP)
    return [pid for pid, _ in children]


def _end_children(pids: list[int]) -> None:
    for pid in pids:  # whatever happened, no node of this run is left on the domain
        for sig in (signal.SIGCONT, signal.SIGKILL):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass


def _run_with_a_stopped_node(tmp_path: Path, node: str, timeout_s: float, *flags: str) -> tuple[str, float, dict]:
    """A separate run (3 s unless `flags` say) whose `node` process is stopped once the plant runs (it must exit
    0): the rest of its stderr, the wall time from the stop to its end, its summary of the robot."""
    out = tmp_path / 'run.json'
    cmd = [*EVAROBOT, 'run', '--processes', 'separate', '--duration', '3', '--json', str(out), *flags]
    proc = subprocess.Popen(cmd, env=dds_env(free_domain()), stderr=subprocess.PIPE, text=True)
    pids: list[int] = []
    try:
        pids = _stop_node_once_started(proc, node)
        start = time.monotonic()
        rest = proc.communicate(timeout=timeout_s)[1]  # a hang fails here
        took_s = time.monotonic() - start
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        _end_children(pids)
    assert proc.returncode == 0, rest
    return rest, took_s, json.loads(out.read_text())['robots'][0]


def test_a_run_whose_estimator_stops_ends_with_a_warning_not_a_hang(tmp_path: Path) -> None:
    """The estimator process stopped once the plant runs: the plant finishes, and the run waits a few
    seconds for the last estimate, says it did not come, and ends (it used to wait for ever)."""
    rest, took_s, robot = _run_with_a_stopped_node(tmp_path, 'estimator', 120.0)
    assert took_s < 60.0, took_s
    assert 'had not sent the estimate of the last step' in rest
    # stopped at the plant's start, the estimator may not have sent any estimate yet (no key in the summary)
    assert robot['steps'] == 3000 and robot.get('estimate_stamp_s', 0.0) < 3.0, robot


def test_a_run_says_when_its_estimator_goes_silent_while_the_plant_runs(tmp_path: Path) -> None:
    """8 s in real time with the estimator stopped at the plant's start: once 5 s pass without an estimate
    while the plant's ground truth still comes, the run says so, once (an estimator whose input DDS cut off
    says nothing itself, docs/known_limits.md)."""
    rest, _, robot = _run_with_a_stopped_node(tmp_path, 'estimator', 120.0, '--duration', '8', '--mode',
                                              'realtime')
    assert rest.count('has sent no estimate for 5 s while its plant runs') == 1, rest
    assert robot['steps'] == 8000, robot


def test_a_run_whose_trajectory_stops_still_gets_its_last_estimate(tmp_path: Path) -> None:
    """The trajectory process stopped once the plant runs: no cmd_vel comes any more, and the estimator
    leaves its samples out after reference_wait_s and still publishes the estimate at their stamps. It used
    to keep its last 200 samples
    waiting for a cmd_vel of their stamps (max_pending), so the run's last estimate never came."""
    rest, _, robot = _run_with_a_stopped_node(tmp_path, 'trajectory', 180.0)
    assert 'had not sent the estimate of the last step' not in rest, rest
    assert robot['steps'] == 3000 and robot['estimate_stamp_s'] == pytest.approx(3.0), robot
