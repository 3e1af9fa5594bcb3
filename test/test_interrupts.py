"""A Ctrl-C handled by the code ends `python -m` with the code's exit code, not by SIGINT."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_SCRIPT = '''
import sys
{importer}
try:
    exec("raise KeyboardInterrupt", {{}})  # as numba's or dataclasses' generated code can be interrupted
except KeyboardInterrupt:
    {handler}
    sys.exit(130)
'''


def _run_module(tmp_path: Path, importer: str, handler: str) -> int:
    (tmp_path / 'interrupted_mod.py').write_text(_SCRIPT.format(importer=importer, handler=handler))
    env_path = f'{tmp_path}:{ROOT}'
    proc = subprocess.run([sys.executable, '-m', 'interrupted_mod'], cwd=tmp_path, capture_output=True, text=True,
                          env={'PYTHONPATH': env_path, 'PATH': '/usr/bin:/bin'}, timeout=60)
    return proc.returncode


def test_python_m_dies_by_sigint_after_a_handled_interrupt_in_exec(tmp_path: Path) -> None:
    # The interpreter's behaviour the helper exists for; if CPython changes it, this says so.
    assert _run_module(tmp_path, '', 'pass') == -2


def test_forget_handled_interrupt_keeps_the_exit_code(tmp_path: Path) -> None:
    code = _run_module(tmp_path, 'from evarobot_lowlevel.interrupts import forget_handled_interrupt',
                       'forget_handled_interrupt()')
    assert code == 130


def test_cli_main_keeps_its_exit_code_after_such_an_interrupt(tmp_path: Path) -> None:
    # cli.main's own exit path: a subcommand that handled the interrupt and returned 130.
    script = '''
import sys
from evarobot_lowlevel import cli

class _Interrupted:
    @staticmethod
    def add_arguments(parser):
        pass

    @staticmethod
    def run(args):
        try:
            exec("raise KeyboardInterrupt", {})
        except KeyboardInterrupt:
            return 130

cli.load_command = lambda name: _Interrupted
sys.exit(cli.main(['sim']))
'''
    (tmp_path / 'interrupted_cli.py').write_text(script)
    proc = subprocess.run([sys.executable, '-m', 'interrupted_cli'], cwd=tmp_path, capture_output=True, text=True,
                          env={'PYTHONPATH': f'{tmp_path}:{ROOT}', 'PATH': '/usr/bin:/bin'}, timeout=60)
    assert proc.returncode == 130, proc.stderr


_HUNG = '''
import ctypes, sys, threading, time
from evarobot_lowlevel.interrupts import exit_after, quiet_exit
threading.Timer(0.2, quiet_exit, args=(5,)).start()  # a Python timer: it needs the GIL
{arm}
print('waiting', flush=True)
ctypes.PyDLL(None).sleep(4)  # libc's sleep with the GIL held, as rclpy's destroy_node in a DDS hang
'''


def _hung(arm: str) -> tuple[int, float, str]:
    start = time.monotonic()
    proc = subprocess.run([sys.executable, '-c', _HUNG.format(arm=arm)], capture_output=True, text=True,
                          env={'PYTHONPATH': str(ROOT), 'PATH': '/usr/bin:/bin'}, timeout=60)
    return proc.returncode, time.monotonic() - start, proc.stdout + proc.stderr


def test_a_hang_holding_the_gil_stops_python_timers() -> None:
    # What exit_after is for: the Python watchdog (exit 5 at 0.2 s) cannot run until the call returns.
    code, took, out = _hung('')
    assert code == 5 and took >= 3.9, (code, took, out)


def test_exit_after_ends_a_process_hung_holding_the_gil() -> None:
    code, took, out = _hung('assert exit_after(0.5, 3)')
    assert code == 3 and took < 3.0, (code, took, out)
    assert out.strip() == 'waiting', out
