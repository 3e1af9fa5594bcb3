"""A Ctrl-C handled by the code ends `python -m` with the code's exit code, not by SIGINT."""

from __future__ import annotations

import subprocess
import sys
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

cli.available = lambda: {'sim': _Interrupted}
sys.exit(cli.main(['sim']))
'''
    (tmp_path / 'interrupted_cli.py').write_text(script)
    proc = subprocess.run([sys.executable, '-m', 'interrupted_cli'], cwd=tmp_path, capture_output=True, text=True,
                          env={'PYTHONPATH': f'{tmp_path}:{ROOT}', 'PATH': '/usr/bin:/bin'}, timeout=60)
    assert proc.returncode == 130, proc.stderr
