"""Real robot sensors (issue 7): quantised encoders, joint_states rates, stamp jitter, no effort.

For each sensor configuration, 100 seeds in batch mode (payload 0-10 kg in 1 kg steps, by seed), the
default disturbance, figure eight, 60 s, every other parameter at its default. Prints tracking RMS
(against the ideal-encoder run of the same seed and payload), saturated steps, the worst payload error
from 20 s (30 s without effort), the J_t error at 60 s, the 95 % interval coverage; then the cost: the
60 s offline run warm and batch robot-steps/s, against the ideal-sensor run measured in the same run.

    .venv/bin/python bench/bench_sensors.py [--seeds N] [--markdown]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

ENC = {'encoder.counts_per_rev': 2464}
JIT = {'joint_states.rate_hz': 100.0, 'joint_states.stamp_jitter_s': 0.001}
# name, overrides, payload error from (s), targets (payload kg, J_t, coverage share) or None (report only)
CONFIGS = [
    ('ideal encoders, 1 kHz (baseline)', {}, 20.0, (0.5, 0.20, 0.90)),
    ('2464 counts, 1 kHz, mt (default)', ENC, 20.0, (0.5, 0.20, 0.90)),
    ('2464 counts, 1 kHz, difference', {**ENC, 'encoder.velocity_method': 'difference'}, 20.0, None),
    ('ideal, 100 Hz, 1 ms jitter', JIT, 20.0, (0.5, 0.20, 0.90)),
    ('2464 counts, 100 Hz, 1 ms jitter', {**ENC, **JIT}, 20.0, (0.5, 0.20, 0.90)),
    ('2464 counts, 100 Hz, no effort', {**ENC, 'joint_states.rate_hz': 100.0, 'joint_states.effort': False},
     30.0, (0.5, 0.25, 0.90)),
    ('2464 counts, 100 Hz, 1 ms jitter, no effort', {**ENC, **JIT, 'joint_states.effort': False}, 30.0, None),
    ('ideal, 20 Hz', {'joint_states.rate_hz': 20.0}, 20.0, None),
    ('8976 counts, 50 Hz', {'encoder.counts_per_rev': 8976, 'joint_states.rate_hz': 50.0}, 20.0, None),
    ('8976 counts, 50 Hz, no effort', {'encoder.counts_per_rev': 8976, 'joint_states.rate_hz': 50.0,
                                       'joint_states.effort': False}, 30.0, None),
    ('ideal, 20 Hz, 5 ms jitter, no effort', {'joint_states.rate_hz': 20.0, 'joint_states.stamp_jitter_s': 0.005,
                                              'joint_states.effort': False}, 30.0, None),
]


def scenarios(overrides: dict, seeds: int) -> list[Scenario]:
    """One scenario per seed; the payload steps through 0..10 kg with the seed."""
    base = Scenario().with_overrides(overrides)
    return [base.with_overrides({'payload.mass_kg': float(s % 11), 'disturbance.seed': s}) for s in range(seeds)]


def study(overrides: dict, seeds: int, late_s: float) -> dict[str, np.ndarray]:
    """Per-seed figures of one configuration."""
    scs = scenarios(overrides, seeds)
    batch = simulate_batch(scs)
    pay_err, j_err, inside = [], [], []
    for sc, est in zip(scs, batch.estimates):
        truth = sc.plant().mass_properties()
        late = est.time_s >= late_s
        pay_err.append(float(np.max(np.abs(est.payload_kg[late] - sc.payload.mass_kg))))
        j_err.append(float(est.inertia_kg_m2[-1] / truth.inertia_p_kg_m2 - 1.0))
        inside.append(abs(est.payload_kg[-1] - sc.payload.mass_kg) <= 1.96 * est.mass_std_kg[-1])
    return {'rms': batch.tracking_rms_m, 'sat': batch.saturated_share, 'pay': np.array(pay_err),
            'jt': np.array(j_err), 'inside': np.array(inside)}


def cost() -> list[str]:
    """60 s offline run warm and batch speed, ideal sensors vs 2464 counts at 100 Hz without effort."""
    lines = []
    configs = [('ideal, 1 kHz', {}), ('2464 counts, 1 kHz', ENC),
               ('2464 counts, 100 Hz, jitter, no effort', {**ENC, **JIT, 'joint_states.effort': False})]
    for name, ov in configs:
        sc = Scenario().with_overrides({'payload.mass_kg': 10.0, **ov})
        simulate(sc)
        times = []
        for _ in range(5):
            start = time.perf_counter()
            simulate(sc)
            times.append(time.perf_counter() - start)
        scs = scenarios(ov, 64)
        simulate_batch(scs[:2])
        btimes = []
        for _ in range(3):
            start = time.perf_counter()
            simulate_batch(scs)
            btimes.append(time.perf_counter() - start)
        rate = 64 * 60_000 / statistics.median(btimes) / 1e6
        lines.append(f'| {name} | {statistics.median(times):.3f} s | {rate:.1f} M robot-steps/s |')
    return lines


def main() -> int:
    """Run the study and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=100)
    parser.add_argument('--no-cost', action='store_true', help='skip the timing part')
    args = parser.parse_args()
    n = args.seeds
    print(f'{n} seeds per configuration (payload = seed mod 11 kg), figure eight, 60 s, default disturbance\n')
    print('| sensors | tracking RMS mm (median / max) | RMS / ideal same seed (max) | saturated steps (max) | '
          'payload within ±0.5 kg (worst error) | J_t error at 60 s (worst) | 95 % interval holds payload | '
          'targets met |')
    print('|---|---|---|---|---|---|---|---|')
    baseline = None
    ok_all = True
    for name, ov, late_s, target in CONFIGS:
        start = time.perf_counter()
        r = study(ov, n, late_s)
        elapsed = time.perf_counter() - start
        if baseline is None:
            baseline = r['rms']
        ratio = r['rms'] / baseline
        within = int(np.sum(r['pay'] <= 0.5))
        cover = int(np.sum(r['inside']))
        verdict = 'report'
        if target is not None:
            good = (bool(np.all(r['pay'] <= target[0])) and bool(np.all(np.abs(r['jt']) <= target[1]))
                    and cover >= target[2] * n and float(np.max(r['sat'])) < 0.01
                    and float(np.max(ratio)) <= 1.5)
            verdict = 'yes' if good else 'NO'
            ok_all &= good
        print(f'| {name} (from {late_s:.0f} s) | {1000 * np.median(r["rms"]):.2f} / {1000 * np.max(r["rms"]):.2f} | '
              f'{np.max(ratio):.2f} | {100 * np.max(r["sat"]):.2f} % | {within}/{n} ({np.max(r["pay"]):.3f} kg) | '
              f'±{100 * np.max(np.abs(r["jt"])):.1f} % | {cover}/{n} | {verdict} |', flush=True)
        print(f'<!-- {elapsed:.1f} s -->', file=sys.stderr)
    if not args.no_cost:
        print('\n| cost (10 kg, warm) | 60 s offline run | batch, 64 robots x 60 s |')
        print('|---|---|---|')
        for line in cost():
            print(line, flush=True)
    print('\nall targets met' if ok_all else '\nsome targets missed')
    return 0


if __name__ == '__main__':
    sys.exit(main())
