"""The model check's flag (issue 29, item 5): how often a wrong motor model is flagged, how often the
nominal robot is, and whether the flagged runs' payload intervals hold the truth.

Each row: a plant (set by `plant.*`) and a sensor setting (the sensors table of docs/sensors.md), seeds
FIRST_SEED.. (held out: the thresholds were chosen before any run and tried on seeds 9000-9002),
payload 0 / 5 / 10 kg by seed mod 3,
figure eight, 60 s, the default disturbance, the robust estimator, offline runs (`simulate`, the
summary's check: model_check/report.py). Printed: runs flagged, the flagged parameters' median size,
the largest |fit / model - 1| of any parameter in the unflagged runs, and the time-coverage of the
payload's 95 % interval from 20 s (noise-only std: mean and smallest over the runs; and with the std
widened by the flagged misfit, its smallest value over the flagged runs).

    .venv/bin/python bench/bench_mismatch_flag.py [--seeds 100] [--first-seed 9500] [--duration 60] [--markdown]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from evarobot_lowlevel.model_check.report import run_summary
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import payload_figures

NOMINAL = Scenario()
FIRST_SEED = 9500
MOTOR = NOMINAL.motor
R_HOT = {'plant.motor.resistance_ohm': 1.25 * MOTOR.resistance_ohm}
ONE_CONSTANT_LOW = {'plant.motor.torque_constant_nm_per_a': 0.9 * MOTOR.torque_constant_nm_per_a,
                    'plant.motor.back_emf_constant_v_s_per_rad': 0.9 * MOTOR.back_emf_constant_v_s_per_rad}
ENC = {'encoder.counts_per_rev': 2464}
JIT = {'joint_states.rate_hz': 100.0, 'joint_states.stamp_jitter_s': 0.001}
NO_EFFORT = {'joint_states.effort': False}
# name, overrides, target: 'flag' (>= 95 % flagged, every flagged run's widened coverage >= 80 %),
# 'quiet' (no run flagged) or None (reported)
ROWS = [
    ('R_a +25 %, effort, ideal encoders 1 kHz', R_HOT, 'flag'),
    ('R_a +25 %, effort, 2464 counts, 100 Hz, 1 ms jitter', {**R_HOT, **ENC, **JIT}, 'flag'),
    ('R_a +25 %, effort, current noise 0.05 A', {**R_HOT, 'plant.current_sensor.noise_std_a': 0.05}, 'flag'),
    ('K_t and K_b -10 % (one motor constant), effort', ONE_CONSTANT_LOW, 'flag'),
    ('R_a +25 %, no effort (not observable)', {**R_HOT, **NO_EFFORT}, None),
    ('nominal, ideal encoders 1 kHz', {}, 'quiet'),
    ('nominal, 2464 counts, 1 kHz, mt', ENC, 'quiet'),
    ('nominal, ideal, 100 Hz, 1 ms jitter', JIT, 'quiet'),
    ('nominal, 2464 counts, 100 Hz, 1 ms jitter', {**ENC, **JIT}, 'quiet'),
    ('nominal, 2464 counts, 100 Hz, no effort', {**ENC, 'joint_states.rate_hz': 100.0, **NO_EFFORT}, 'quiet'),
    ('nominal, current noise 0.05 A, offset 0.02 A', {'plant.current_sensor.noise_std_a': 0.05,
                                                      'plant.current_sensor.offset_a': 0.02}, 'quiet'),
]


def study(overrides: dict, seeds: int, first: int, duration_s: float) -> dict[str, object]:
    """Figures of one row over its seeds."""
    flagged, sizes, quiet_rel, cov_noise, cov_wide = 0, [], [], [], []
    for s in range(seeds):
        seed = first + s
        sc = NOMINAL.with_overrides({**overrides, 'sim.duration_s': duration_s, 'disturbance.seed': seed,
                                     'payload.mass_kg': 5.0 * (seed % 3)})
        log = simulate(sc)
        summ = run_summary(log, sc)
        params = summ['model_mismatch']['parameters']
        if summ['model_mismatch_flagged']:
            flagged += 1
            sizes += [p['relative'] for p in params if p['flagged']]
            cov_noise.append(summ['payload_coverage_noise_only'])
            cov_wide.append(summ['payload_coverage'])
        else:
            quiet_rel += [abs(p['relative']) for p in params]
            cov_noise.append(payload_figures(log.estimates, log.true_inertia)['payload_coverage'])
    return {'runs': seeds, 'flagged': flagged, 'size': float(np.median(sizes)) if sizes else float('nan'),
            'quiet_max_rel': max(quiet_rel) if quiet_rel else float('nan'),
            'coverage': float(np.mean(cov_noise)), 'coverage_min': min(cov_noise),
            'wide_min': min(cov_wide) if cov_wide else float('nan')}


def main() -> int:
    """Print the table; exit 1 when a target row misses its target."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=100)
    parser.add_argument('--first-seed', type=int, default=FIRST_SEED)
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--markdown', action='store_true')
    args = parser.parse_args()
    head = ['row', 'flagged', 'median flagged size', 'largest misfit, unflagged runs',
            '95 % coverage, noise only (mean / smallest)',
            'smallest widened coverage, flagged runs', 'target']
    sep = ' | ' if args.markdown else '  '
    wrap = (lambda cells: '| ' + sep.join(cells) + ' |') if args.markdown else sep.join  # noqa: E731
    print(wrap(head))
    if args.markdown:
        print('|' + '---|' * len(head))
    missed = []
    pct = lambda x: '-' if x != x else f'{100 * x:+.1f} %'  # noqa: E731
    for name, overrides, target in ROWS:
        f = study(overrides, args.seeds, args.first_seed, args.duration)
        ok = {'flag': f['flagged'] >= 0.95 * f['runs'] and not f['wide_min'] < 0.8,
              'quiet': f['flagged'] == 0, None: True}[target]
        if not ok:
            missed.append(name)
        print(wrap([name, f"{f['flagged']}/{f['runs']}", pct(f['size']),
                    '-' if f['quiet_max_rel'] != f['quiet_max_rel'] else f"{100 * f['quiet_max_rel']:.1f} %",
                    f"{100 * f['coverage']:.1f} % / {100 * f['coverage_min']:.1f} %",
                    '-' if f['wide_min'] != f['wide_min'] else f"{100 * f['wide_min']:.1f} %",
                    {'flag': '>= 95 % flagged, coverage >= 80 %', 'quiet': 'none flagged', None: '-'}[target]
                    + ('' if ok else ' MISSED')]))
        sys.stdout.flush()
    return 1 if missed else 0


if __name__ == '__main__':
    sys.exit(main())
