"""The many-bags tables of `evarobot analyze` and `evarobot estimate` on 1 and 2 workers, side by side in one run.

Makes BAGS bags of DURATION s (`evarobot sim --bag`, seeds and payloads differing), then runs each command
over the folder of bags as a whole process: in this process (`--workers 0`), and on an embedded LocalCluster
of 1 and of 2 workers. Prints rows/s of the whole process, of the rows alone (from the workers ready to
the last row; in this process: the whole computation) and the ratios 2 / 1.

    .venv/bin/python bench/bench_many_bags.py [--bags 8] [--duration 10]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def evarobot(*args: object) -> tuple[float, str]:
    """Run `evarobot ARGS`; the whole process's wall time and its stdout."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, '-m', 'evarobot_lowlevel', *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, check=True)
    return time.perf_counter() - start, done.stdout


def make_bags(folder: Path, count: int, duration_s: float) -> None:
    """`count` bags, two simulations at a time."""
    procs: list[subprocess.Popen] = []
    for i in range(count):
        procs.append(subprocess.Popen([sys.executable, '-m', 'evarobot_lowlevel', 'sim', '--duration', str(duration_s),
                                       '--payload', str(2 * i), '--seed', str(i), '--bag', str(folder / f'bag{i:02d}')],
                                      cwd=ROOT, stdout=subprocess.DEVNULL))
        if len(procs) == 2:
            for proc in procs:
                assert proc.wait() == 0
            procs = []
    for proc in procs:
        assert proc.wait() == 0


def main() -> int:
    """Make the bags, time the six runs, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--bags', type=int, default=8)
    parser.add_argument('--duration', type=float, default=10.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fleet = Path(tmp) / 'fleet'
        fleet.mkdir()
        make_bags(fleet, args.bags, args.duration)
        print(f'{args.bags} bags of {args.duration:g} s')
        print('| command | workers | whole process s | rows/s whole | starting workers s | rows s | rows/s rows |')
        print('|---|---|---|---|---|---|---|')
        for kind in ('analyze', 'estimate'):
            whole, rows = {}, {}
            for workers in (0, 1, 2):
                wall, out = evarobot(kind, fleet, '--out', Path(tmp) / f'{kind}{workers}', '--workers', workers,
                                     '--no-progress')
                compute = float(re.search(r' in ([0-9.]+) s', out).group(1))  # type: ignore[union-attr]
                started = re.search(r'\(([0-9.]+) s of it starting them\)', out)
                start_s = float(started.group(1)) if started else 0.0
                whole[workers], rows[workers] = args.bags / wall, args.bags / (compute - start_s)
                print(f'| {kind} | {workers or "in this process"} | {wall:.1f} | {whole[workers]:.2f} | '
                      f'{start_s:.1f} | {compute - start_s:.1f} | {rows[workers]:.2f} |')
            print(f'{kind}: 2 workers / 1 worker: whole process {whole[2] / whole[1]:.2f}x, '
                  f'rows alone {rows[2] / rows[1]:.2f}x')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
