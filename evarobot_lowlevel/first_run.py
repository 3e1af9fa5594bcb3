"""A first run that talks: with an empty numba cache, say that the kernels compile, for how long, and tick.

numba compiles a kernel the first time it is called and caches it (`_jit._cache_dir`, one folder per
version of the kernel sources). From an empty cache that takes a minute or more, in which a command
would otherwise print nothing. No ROS here, and no kernel: importing this module compiles nothing.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

# Seconds a command's first run compiles from an empty cache on the project's 2-core machine, otherwise
# idle (docs/performance.md, "First run": the CPU seconds of one compiling process). A loaded machine
# takes longer; the ticks say how long so far.
EXPECTED_S = {'sim': 60, 'run': 50, 'demo': 60}  # demo: the offline loop and the nodes' kernels side by side
TICK_S = 15.0


def cache_is_cold() -> bool:
    """Whether numba's cache folder of this source version holds no kernel yet (False with numba off)."""
    import evarobot_lowlevel._jit as jit  # sets NUMBA_CACHE_DIR

    folder = os.environ.get('NUMBA_CACHE_DIR')
    if not jit.ENABLED or not folder:
        return False
    return not any(Path(folder).rglob('*.nbi'))


@contextmanager
def compile_notice(command: str, cold: bool | None = None, stream: TextIO | None = None,
                   tick_s: float = TICK_S) -> Iterator[bool]:
    """Around a command's first kernel calls: with a cold cache, one line before, a tick every `tick_s`
    seconds while they last, and one line after. Yields whether the cache was cold."""
    cold = cache_is_cold() if cold is None else cold
    if not cold:
        yield False
        return
    out = sys.stderr if stream is None else stream
    expected = EXPECTED_S.get(command, 60)
    _say(out, f'evarobot {command}: compiling kernels for the first run, about {expected} s '
              f'(once per install; later runs load them from the cache) ...')
    start = time.monotonic()
    stop = threading.Event()

    def tick() -> None:
        """A line every tick_s seconds until the compile is done."""
        while not stop.wait(tick_s):
            _say(out, f'evarobot {command}: still compiling, {time.monotonic() - start:.0f} s so far ...')

    ticker = threading.Thread(target=tick, name='compile-notice', daemon=True)
    ticker.start()
    try:
        yield True
    finally:
        stop.set()
        ticker.join()
    _say(out, f'evarobot {command}: kernels compiled and cached in {time.monotonic() - start:.0f} s')


def run_side_by_side(snippets: Mapping[str, str], jobs: int | None = None,
                     on_tick: Callable[[list[str], int, float], None] | None = None, tick_s: float = TICK_S,
                     timeout_s: float | None = None, cwd: str | Path | None = None) -> list[tuple[str, str]]:
    """Run each named Python snippet in a child process, `jobs` at once (default: the cores).

    numba compiles a kernel in one thread, so two entry points compile in the time of the longer. Every
    `tick_s` seconds while children run, `on_tick(running names, done count, seconds so far)`. Returns
    (name, last line of its stderr) of each child that failed; raises TimeoutError after `timeout_s`.
    A child's stderr goes to a file, so a talkative one never blocks on a full pipe.
    """
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(snippets)))
    pending = list(snippets)
    running: dict[str, tuple[subprocess.Popen, TextIO]] = {}
    failed: list[tuple[str, str]] = []
    start = time.monotonic()
    next_tick = start + tick_s
    try:
        while pending or running:
            while pending and len(running) < jobs:
                name = pending.pop(0)
                err = tempfile.TemporaryFile('w+')
                running[name] = (subprocess.Popen([sys.executable, '-c', snippets[name]], cwd=cwd,
                                                  stdout=subprocess.DEVNULL, stderr=err, text=True), err)
            time.sleep(0.2)
            for name in [n for n, (proc, _) in running.items() if proc.poll() is not None]:
                proc, err = running.pop(name)
                if proc.returncode:
                    err.seek(0)
                    failed.append((name, (err.read().strip().splitlines() or [f'exit {proc.returncode}'])[-1]))
                err.close()
            now = time.monotonic()
            if timeout_s is not None and now - start > timeout_s:
                raise TimeoutError(f'compiling took over {timeout_s:.0f} s')
            if running and on_tick is not None and now >= next_tick:
                next_tick = now + tick_s
                on_tick(list(running), len(snippets) - len(pending) - len(running), now - start)
    finally:
        for proc, err in running.values():  # Ctrl-C or the time limit while compiling
            proc.kill()
            proc.wait()
            err.close()
    return failed


def compile_side_by_side(snippets: Sequence[str], jobs: int | None = None) -> None:
    """`run_side_by_side` of kernel calls that compile into the cache; EvarobotError with the first failing
    child's last line."""
    from evarobot_lowlevel.errors import EvarobotError

    failed = run_side_by_side({str(i): code for i, code in enumerate(snippets)}, jobs)
    if failed:
        raise EvarobotError(f'compiling the kernels failed: {failed[0][1]}')


def _say(stream: TextIO, line: str) -> None:
    """One line, flushed at once (stderr may be a pipe)."""
    try:
        stream.write(line + '\n')
        stream.flush()
    except (OSError, ValueError):  # a closed pipe must not end the run
        pass
