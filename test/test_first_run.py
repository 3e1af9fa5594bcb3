"""A first run that talks (first_run.compile_notice): one line before compiling, ticks while it lasts, one
after; nothing once the cache holds kernels."""

from __future__ import annotations

import io
import subprocess
import time
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT

# A real numba compile into an empty cache folder, inside the notice, in a process of its own.
COLD = """
import time
import numba
from evarobot_lowlevel.first_run import cache_is_cold, compile_notice

print('cold before:', cache_is_cold(), flush=True)
with compile_notice('sim', tick_s=0.2) as cold:
    f = numba.njit(cache=True)(lambda x: x + 1)
    assert f(1) == 2
    time.sleep(0.7)
print('said cold:', cold, flush=True)
print('cold after:', cache_is_cold(), flush=True)
"""


@pytest.mark.timeout(120)
def test_an_empty_cache_says_it_compiles_ticks_and_says_when_done(tmp_path: Path) -> None:
    cache = tmp_path / 'numba-cache'
    cache.mkdir()
    env = {'PATH': '/usr/bin:/bin', 'NUMBA_CACHE_DIR': str(cache), 'PYTHONPATH': str(ROOT), 'HOME': str(tmp_path)}
    module = tmp_path / 'cold.py'  # numba caches functions of a file, not of `-c` code
    module.write_text(COLD)
    done = subprocess.run([PYTHON, str(module)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=100)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ['cold before: True', 'said cold: True', 'cold after: False']
    lines = done.stderr.splitlines()
    assert lines[0].startswith('evarobot sim: compiling kernels for the first run, about ')
    assert lines[0].split('about ')[1].split(' s')[0].isdigit()
    ticks = [line for line in lines[1:-1] if 'still compiling' in line]
    assert len(ticks) >= 2 and len(ticks) == len(lines) - 2, lines
    assert lines[-1].startswith('evarobot sim: kernels compiled and cached in ')
    assert any(cache.rglob('*.nbi'))


@pytest.mark.timeout(30)
def test_a_warm_cache_says_nothing() -> None:
    from evarobot_lowlevel.first_run import compile_notice

    out = io.StringIO()
    with compile_notice('run', cold=False, stream=out, tick_s=0.01) as cold:
        time.sleep(0.05)
    assert cold is False and out.getvalue() == ''


@pytest.mark.timeout(30)
def test_an_interrupted_compile_stops_ticking_and_claims_nothing() -> None:
    from evarobot_lowlevel.first_run import compile_notice

    out = io.StringIO()
    with pytest.raises(KeyboardInterrupt), compile_notice('demo', cold=True, stream=out, tick_s=0.01):
        time.sleep(0.05)
        raise KeyboardInterrupt
    said = out.getvalue()
    time.sleep(0.05)
    assert out.getvalue() == said  # the ticker has stopped
    assert said.startswith('evarobot demo: compiling kernels') and 'compiled and cached' not in said


@pytest.mark.timeout(60)
def test_compile_side_by_side_runs_the_parts_at_once_and_names_a_failure(tmp_path: Path) -> None:
    from evarobot_lowlevel.errors import EvarobotError
    from evarobot_lowlevel.first_run import compile_side_by_side

    def part(name: str) -> str:  # a child that notes when it ran
        return (f'import time, pathlib\nt = time.monotonic()\ntime.sleep(1.0)\n'
                f'pathlib.Path({str(tmp_path / name)!r}).write_text(f"{{t}} {{time.monotonic()}}")\n')

    compile_side_by_side([part('a'), part('b')], jobs=2)
    (a0, a1), (b0, b1) = (map(float, (tmp_path / n).read_text().split()) for n in 'ab')
    assert a0 < b1 and b0 < a1, 'the two parts did not overlap'
    with pytest.raises(EvarobotError, match='compiling the kernels failed: no compiler here'):
        compile_side_by_side([part('c'), 'raise SystemExit("no compiler here")'], jobs=1)
    assert (tmp_path / 'c').exists()


@pytest.mark.timeout(30)
def test_a_child_that_writes_much_to_stderr_does_not_block() -> None:
    from evarobot_lowlevel.first_run import run_side_by_side

    noisy = 'import sys\nsys.stderr.write("numba warning\\n" * 50000)\n'  # 700 kB: beyond a pipe's buffer
    assert run_side_by_side({'noisy': noisy, 'bad': noisy + 'raise SystemExit("last words")'}) == \
        [('bad', 'last words')]
