"""The live payload-change test, many times in a row: on a quiet machine and beside busy loops.

    .venv/bin/python bench/bench_live_change.py [--runs 20] [--busy 0|1|2] [--test NODEID]

Runs `test/test_nodes_behaviour.py::test_payload_change_tracked_by_estimator` (0 -> 10 kg through the plant's
parameter service at 18 s of a lockstep graph of real node processes; the estimate 9-10 s after the change
within 1 kg of 10 kg, and 10 s after it within 0.5 kg of `simulate()` with the change at the live change's
stamp) as a fresh pytest process each time, with `--busy` CPU-bound loops pinned one per core (taskset)
while it runs (`--test` another live test: test_estimator_that_falls_behind_says_what_it_lost prints its
counts too). Prints one line per run with the test's figures, the pass count, and how far the live
estimate was from the offline one (median, max, and how many runs within 0.05 kg); exit 1 if any run failed.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEST = 'test/test_nodes_behaviour.py::test_payload_change_tracked_by_estimator'
BUSY_LOOP = 'while True: pass'


def start_busy(count: int) -> list[subprocess.Popen]:
    """`count` busy loops, the i-th pinned to core i (when taskset is there)."""
    procs = []
    cores = os.cpu_count() or 1
    for i in range(count):
        pin = ['taskset', '-c', str(i % cores)] if shutil.which('taskset') else []
        procs.append(subprocess.Popen([*pin, sys.executable, '-c', BUSY_LOOP]))
    return procs


FIGURE_LINES = ('live change:', 'falls behind:')  # the figures the live tests print (pytest -s)
FIGURES = re.compile(r'live (-?[\d.]+) kg, offline (-?[\d.]+) kg')


def one_run(test: str, timeout_s: float) -> tuple[bool, float, str, str, float | None]:
    """(passed, wall seconds, the failure's last lines, the test's figures line, |live - offline| kg) of one
    pytest process."""
    t0 = time.perf_counter()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    try:
        proc = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-s', '-p', 'no:cacheprovider', test],
                              cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout_s)
        ok, out = proc.returncode == 0, proc.stdout
    except subprocess.TimeoutExpired as exc:
        ok, out = False, f'timed out after {timeout_s:g} s\n{exc.stdout or ""}'
    tail = '' if ok else '\n'.join(line for line in out.splitlines() if line.startswith(('E ', 'FAILED')))[-2000:]
    figures = next((line.strip() for line in out.splitlines() if line.startswith(FIGURE_LINES)), '')
    found = FIGURES.search(figures)
    gap = abs(float(found.group(1)) - float(found.group(2))) if found else None
    return ok, time.perf_counter() - t0, tail, figures, gap


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=20)
    ap.add_argument('--busy', type=int, default=0, help='busy loops pinned one per core while the test runs')
    ap.add_argument('--test', default=TEST, help='pytest node id')
    ap.add_argument('--timeout', type=float, default=600.0, help='wall seconds per run')
    args = ap.parse_args()
    busy = start_busy(args.busy)
    passed = 0
    gaps: list[float] = []
    try:
        for i in range(args.runs):
            ok, wall_s, tail, figures, gap = one_run(args.test, args.timeout)
            passed += ok
            if gap is not None:
                gaps.append(gap)
            load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else math.nan
            print(f'run {i + 1:2d}/{args.runs}: {"pass" if ok else "FAIL"} in {wall_s:.0f} s, load {load:.1f}; {figures}'
                  + (f'\n{tail}' if tail else ''), flush=True)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    print(f'{passed} of {args.runs} passed with {args.busy} busy loop(s)')
    if gaps:
        print(f'|live - offline| 10 s after the change: median {statistics.median(gaps):.4f} kg, max {max(gaps):.4f} kg'
              f' ({sum(g <= 0.05 for g in gaps)} of {len(gaps)} within 0.05 kg)')
    return 0 if passed == args.runs else 1


if __name__ == '__main__':
    raise SystemExit(main())
