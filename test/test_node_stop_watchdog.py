"""A node without data whose teardown hangs after Ctrl-C still ends (nodes/process.py: the stop watchdog)."""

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

# A real rclpy node run by run_node, as every installed node is; its close() hangs (as rclpy's or the DDS
# layer's teardown once did in test_packaging), and the watchdog is shortened to keep the test quick.
SCRIPT = """
import ctypes, sys, time
from rclpy.node import Node
from evarobot_lowlevel.nodes import process

process.STOP_WATCHDOG_S = 2.0

class Hangs(Node):
    def __init__(self):
        super().__init__('hangs_in_close')
        self.ticks = 0
        self.create_timer(0.05, self.tick)

    def tick(self):
        self.ticks += 1
        if self.ticks == 3:
            print('running', flush=True)

    def close(self):
        print('closing', flush=True)
        if sys.argv[1] == 'holds-gil':  # as rclpy's destroy_node hung in the DDS layer (test_packaging)
            ctypes.PyDLL(None).sleep(120)
        time.sleep(120)

process.run_node(Hangs, build_owns_data=sys.argv[1] == 'owns')
"""


def _stop_after_running(tmp_path: Path, kind: str, wait_s: float) -> tuple[int | None, float, str]:
    """Start the script, SIGINT once it runs; (exit code or None if still alive after wait_s, seconds, log)."""
    script = tmp_path / 'hangs.py'
    script.write_text(SCRIPT)
    log = tmp_path / f'{kind}.log'
    with log.open('w') as out:
        proc = subprocess.Popen([sys.executable, str(script), kind], cwd=tmp_path, stdout=out,
                                stderr=subprocess.STDOUT, env=ros_env(free_domain(), PYTHONPATH=str(ROOT)))
    try:
        deadline = time.monotonic() + 60
        while 'running' not in log.read_text():
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()[-2000:]
            time.sleep(0.05)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        try:
            code: int | None = proc.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            code = None
        return code, time.monotonic() - sent, log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_node_without_data_ends_quietly_when_its_teardown_hangs(tmp_path: Path) -> None:
    pytest.importorskip('rclpy')
    code, waited_s, text = _stop_after_running(tmp_path, 'no-data', 30.0)
    assert 'closing' in text, text[-2000:]
    assert code == 0, (code, text[-2000:])
    assert 1.5 < waited_s < 10.0, f'{waited_s:.1f} s from SIGINT to exit (watchdog 2 s)'
    assert 'Traceback' not in text and 'Exception ignored' not in text, text[-2000:]


def test_the_recorder_kind_is_never_cut_short_by_the_watchdog(tmp_path: Path) -> None:
    pytest.importorskip('rclpy')
    code, _, text = _stop_after_running(tmp_path, 'owns', 6.0)
    assert 'closing' in text, text[-2000:]
    assert code is None, f'a node that owns data (a bag being closed) ended {code} while closing'


def test_a_node_whose_teardown_hangs_holding_the_gil_still_ends(tmp_path: Path) -> None:
    """No Python code runs again (the 2 s watchdog cannot); the C-level deadline ends it, exit 0."""
    pytest.importorskip('rclpy')
    from evarobot_lowlevel.nodes.process import HARD_EXIT_GRACE_S

    code, waited_s, text = _stop_after_running(tmp_path, 'holds-gil', 30.0)
    assert 'closing' in text, text[-2000:]
    assert code == 0, (code, text[-2000:])
    assert 2.0 + HARD_EXIT_GRACE_S - 0.5 < waited_s < 15.0, f'{waited_s:.1f} s from SIGINT to exit'
    assert 'Traceback' not in text, text[-2000:]
