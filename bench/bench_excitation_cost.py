"""The excitation's cost in the offline loop: the 60 s paper scenario (10 kg, robust estimator, step log), warm,
with trajectory.excitation off, auto and always; wall and CPU seconds, best of --repeat (issue target:
auto at most 0.05 s).

    .venv/bin/python bench/bench_excitation_cost.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import time

from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate


def main() -> int:
    """Print one line per excitation mode."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=7)
    args = parser.parse_args()
    for mode in ('off', 'auto', 'always'):
        scenario = Scenario().with_overrides({'payload.mass_kg': 10.0, 'trajectory.excitation': mode})
        simulate(scenario)  # compile or load
        wall, cpu = [], []
        for _ in range(args.repeat):
            t, c = time.perf_counter(), time.process_time()
            simulate(scenario)
            wall.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        print(f'{mode:6s}: {min(wall):.4f} s wall, {min(cpu):.4f} s CPU (best of {args.repeat}); '
              f'load {os.getloadavg()[0]:.1f}', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
