"""Where a warm offline run goes: the 60 s scenario of `bench/run.py`'s core section split by part.

`simulate(scenario)` is a `Stepper`: its set-up (`prepare`: the scenario's arrays, trajectory, disturbance,
stamps, constants; then the logs' allocation and the loop's initial state), the compiled closed loop (`Stepper.advance`, every step), then `build_log` (the estimates of
the estimator's snapshot rows, the SimLog's columns). The robust estimator's published output is computed
again per snapshot row there (`estimation.estimator.physical`: the estimate's covariance and the drift
check, both equations) and is shown apart. Each part is timed on its own, best of --repeat in CPU seconds
(the machine's other load counts less there), rounds alternated between the modes; the whole `simulate`
call beside it shows what the parts add up to (the logs are allocated zeroed and their pages are first
written in the closed loop, which a part timed alone on a warm allocator may not pay).

    .venv/bin/python bench/bench_offline_parts.py [--repeat 9] [--payload-kg 10] [--markdown]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from evarobot_lowlevel.estimation.estimator import physical
from evarobot_lowlevel.estimation.model import robust_constants
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper, build_log, prepare, simulate

PARTS = ('prepare', 'set-up, prepare included', 'closed loop', 'build_log', 'of it: estimator output',
         'whole simulate')


def cpu_best(func, repeat: int) -> float:
    """Smallest process CPU seconds of `repeat` calls of `func`."""
    best = float('inf')
    for _ in range(repeat):
        start = time.process_time()
        func()
        best = min(best, time.process_time() - start)
    return best


def loop_cpu(scenario: Scenario, log_steps: bool) -> float:
    """CPU seconds of one run's closed loop alone (`Stepper.advance`; its set-up not counted)."""
    run = Stepper(scenario, log_steps)
    start = time.process_time()
    run.advance(run.steps + 1)
    return time.process_time() - start


def parts(scenario: Scenario, log_steps: bool, repeat: int) -> dict[str, float]:
    """CPU seconds (best of `repeat`) of each of PARTS for one scenario."""
    loop_best = min(loop_cpu(scenario, log_steps) for _ in range(repeat))
    run = Stepper(scenario, log_steps)
    run.advance(run.steps + 1)
    params, model = scenario.estimator, scenario.estimator_model()
    rc = robust_constants(params, model)
    share = np.zeros((len(run.est_log), 2))
    return {
        'prepare': cpu_best(lambda: prepare(scenario), repeat),
        'set-up, prepare included': cpu_best(lambda: Stepper(scenario, log_steps), repeat),
        'closed loop': loop_best,
        'build_log': cpu_best(lambda: build_log(scenario, run.prep, run.est_log, run.step_log, run.summary), repeat),
        'of it: estimator output': cpu_best(lambda: physical(params, model, rc, run.est_log, share), repeat),
        'whole simulate': cpu_best(lambda: simulate(scenario, log_steps), repeat),
        'snapshots': float(len(run.est_log)),
    }


def main() -> int:
    """Print the parts per estimator mode, with and without the step log."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=9, help='calls per part (the best counts)')
    parser.add_argument('--rounds', type=int, default=2, help='rounds, alternated between the modes')
    parser.add_argument('--payload-kg', type=float, default=10.0)
    parser.add_argument('--markdown', action='store_true', help='print a markdown table')
    args = parser.parse_args()
    cases = [(mode, log) for mode in ('robust', 'paper') for log in (True, False)]
    scenarios = {mode: Scenario().with_overrides({'payload.mass_kg': args.payload_kg, 'estimator.mode': mode})
                 for mode in ('robust', 'paper')}
    print('compiling the offline loop if the cache does not hold it yet ...', flush=True)
    for scenario in scenarios.values():
        simulate(scenario, log_steps=True)
        simulate(scenario, log_steps=False)
    best: dict[tuple[str, bool], dict[str, float]] = {}
    for r in range(args.rounds):
        for case in cases:
            got = parts(scenarios[case[0]], case[1], args.repeat)
            best[case] = got if case not in best else {k: min(v, got[k]) for k, v in best[case].items()}
            print(f'round {r + 1}/{args.rounds}: {case[0]}, step log {"on" if case[1] else "off"} done', flush=True)
    load = os.getloadavg()[0]
    head = '| 60 s, warm, CPU ms (best) | ' + ' | '.join(PARTS) + ' |'
    if args.markdown:
        print(f'\n{args.payload_kg:g} kg payload, default disturbance; load {load:.1f}; best of {args.repeat} x '
              f'{args.rounds} rounds\n')
        print(head)
        print('|' + '---|' * (len(PARTS) + 1))
    for (mode, log), got in best.items():
        cells = [f'{1e3 * got[p]:.1f}' for p in PARTS]
        label = f'{mode}, step log {"on" if log else "off"} ({got["snapshots"]:.0f} snapshots)'
        if args.markdown:
            print(f'| {label} | ' + ' | '.join(cells) + ' |')
        else:
            print(f'{label}: ' + ', '.join(f'{p} {c} ms' for p, c in zip(PARTS, cells)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
