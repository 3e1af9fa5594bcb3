"""`evarobot estimate` and `evarobot analyze` as whole processes, beside a plain rosbags read and their floors.

    .venv/bin/python bench/bench_bag_commands.py [--duration-s 60] [--repeats 3]

Writes a `--duration-s` bag and a 0.1 s bag with `evarobot sim --bag`, then times, alternated round by
round so each sees the same load: `estimate BAG` (writes BAG_estimate, the input's topics copied),
`estimate BAG --csv`, `analyze BAG`, a plain rosbags read and deserialise of every message of BAG
(`AnyReader`), and the floors: the same two commands on the 0.1 s bag (the process start, the imports
and loading the compiled kernels from the cache, with almost no data), `python -c "import numba"`, and numba
with one of the package's cached kernels loaded and called (`ONE_KERNEL`: the first load in a process
also loads numba's typing registries), below which no process that runs a numba kernel starts.
Each figure is the median of the rounds, wall and CPU (user + system) of the whole process. The issue's
targets: analyze at most 0.5x the rosbags read, estimate at most 1.0 s; a floor above a target shows
what no work on the bag's path can reach.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROSBAGS_READ = '''
import sys
from pathlib import Path
from rosbags.highlevel import AnyReader
with AnyReader([Path(sys.argv[1])]) as reader:
    for conn, _t, raw in reader.messages():
        reader.deserialize(raw, conn.msgtype)
'''


ONE_KERNEL = '''
import numpy as np
from evarobot_lowlevel.estimation.linalg import inv3
inv3(np.eye(3).ravel(), np.empty(9))
'''


def timed(cmd: list[str], cwd: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one child process (which must exit 0)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f'{" ".join(cmd)} failed: {proc.stderr.strip()[-400:]}')
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def main() -> int:
    """Make the bags, time every command, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=60.0)
    parser.add_argument('--repeats', type=int, default=3)
    opts = parser.parse_args()
    py = sys.executable
    cli = [py, '-m', 'evarobot_lowlevel']
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for name, dur in (('big', opts.duration_s), ('tiny', 0.1)):
            (tmp / name).mkdir()
            timed([*cli, 'sim', '--duration', f'{dur:g}', '--bag', str(tmp / name / 'bag')], tmp)
        big, tiny = tmp / 'big' / 'bag', tmp / 'tiny' / 'bag'
        cases = {
            f'estimate, {opts.duration_s:g} s bag (copy + estimates)': lambda: [*cli, 'estimate', str(big)],
            f'estimate --csv, {opts.duration_s:g} s bag': lambda: [*cli, 'estimate', str(big), '--csv', str(tmp / 'e.csv')],
            f'analyze, {opts.duration_s:g} s bag': lambda: [*cli, 'analyze', str(big), '--out', str(tmp / 'an')],
            f'rosbags read + deserialise, {opts.duration_s:g} s bag': lambda: [py, '-c', ROSBAGS_READ, str(big)],
            'floor: estimate, 0.1 s bag': lambda: [*cli, 'estimate', str(tiny)],
            'floor: analyze, 0.1 s bag': lambda: [*cli, 'analyze', str(tiny), '--out', str(tmp / 'an_tiny')],
            'floor: python -c "import numba"': lambda: [py, '-c', 'import numba'],
            'floor: numba and one cached kernel called': lambda: [py, '-c', ONE_KERNEL],
        }
        times: dict[str, list[tuple[float, float]]] = {k: [] for k in cases}
        load0 = os.getloadavg()[0]
        for _ in range(opts.repeats):
            for label, cmd in cases.items():
                for out in (tmp / 'big' / 'bag_estimate', tmp / 'tiny' / 'bag_estimate', tmp / 'an', tmp / 'an_tiny',
                            tmp / 'e.csv'):
                    if out.is_dir():
                        shutil.rmtree(out)
                    elif out.exists():
                        out.unlink()
                times[label].append(timed(cmd(), tmp))
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
    read = med[f'rosbags read + deserialise, {opts.duration_s:g} s bag']
    print(f'whole processes, median of {opts.repeats} alternated rounds; load {load0:.1f} -> '
          f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    print('| command | wall s | CPU s | CPU / rosbags read |\n|---|---|---|---|')
    for label, (wall, cpu) in med.items():
        print(f'| {label} | {wall:.2f} | {cpu:.2f} | {cpu / read[1]:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
