"""The torques' timing in the block integrals: the measured torques' lead (`estimator.robust.effort_lead_s`) and
the current's lag behind the torques formed from the voltage (the model's L / R): the bias each removes.

The simulated driver holds each voltage over the 1 ms control period and samples the current at the update.
Between updates the current relaxes exponentially (L / R = 1.16 ms), and the trapezoid rule on its samples is
the integral of the samples taken about h^2 R / (12 L) = 71 us later (`estimation.model.effort_lead_s`). The
reference instruments lead the loop's response, so they read that shift as a few parts in 10^4 of the mass.
Rows: the payload error at 30 s noise-free (excitation off and always); then per case 100 runs (payloads
0-10 kg, seeds from --seed0, the default disturbance), the share of the settled samples whose 95 % interval
holds the truth, the mean error and the median std over the RMS error: steady with the excitation always on
(from 20 s) and +6 kg changes with `auto` (bench_robust.py's runs, from 10 s after the change).

A second table takes the same rows without effort (`joint_states.effort: false`: the torques formed from
the mean voltage, `EstimatorModel.torque_from_voltage`), whose current lags them by L / R (1.16 ms): the
measured torques (lead 0) beside the formed ones with the model's inductance at its floor (1e-7 H: no lag
taken off; the plant keeps 0.72 mH through `plant.motor.inductance_h`) and at the motor's (the default).

    python bench/bench_effort_lead.py [--seeds 100] [--seed0 5000]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import bench_robust  # bench/, the same folder
from evarobot_lowlevel.estimation.model import effort_lead_s
from evarobot_lowlevel.model.params import MotorParams
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.summary import truth_at

LEAD_S = effort_lead_s(MotorParams(), 0.001)
KEY = 'estimator.robust.effort_lead_s'
LEADS = ({KEY: 0.0}, {KEY: LEAD_S})  # the columns of the first table
# The second table's: measured torques; formed from the voltage without the lag (the model's L at its floor, the
# plant's the motor's); formed from the voltage with the model's L / R.
VOLTAGE = ({}, {'joint_states.effort': False, 'motor.inductance_h': 1e-7,
                'plant.motor.inductance_h': MotorParams().inductance_h}, {'joint_states.effort': False})


def noise_free_rows(columns: tuple[dict, ...]) -> list[str]:
    """Payload error at 30 s without disturbance, per excitation and payload, one column per override set."""
    rows = []
    for excitation in ('off', 'always'):
        for kg in (1.0, 5.0, 9.0):
            errors = []
            for extra in columns:
                sc = Scenario().with_overrides({'disturbance.std_nm': 0.0, 'trajectory.excitation': excitation,
                                                'payload.mass_kg': kg, 'sim.duration_s': 30.0, **extra})
                batch = simulate_batch([sc])
                est, truth = batch.estimates[0], batch.true_inertia[0]
                errors.append(est.payload_kg[-1] - truth_at(truth, est.time_s[-1:])[0])
            rows.append(f'| noise-free, excitation {excitation}, {kg:.0f} kg | error at 30 s | '
                        + ' | '.join(f'{e:+.4f} kg' for e in errors) + ' |')
    return rows


def scored(estimates: list, truths: list, masks: list) -> str:
    """Coverage, mean error and median std / RMS error over the masked samples of all runs."""
    err = np.concatenate([(e.payload_kg - truth_at(t, e.time_s))[m] for e, t, m in zip(estimates, truths, masks)])
    std = np.concatenate([e.mass_std_kg[m] for e, m in zip(estimates, masks)])
    rms = float(np.sqrt(np.mean(err**2)))
    return f'{np.mean(np.abs(err) <= 1.96 * std):.1%}, mean {err.mean():+.3f} kg, std / RMS {np.median(std) / rms:.2f}'


def noisy_rows(seeds: int, columns: tuple[dict, ...]) -> list[str]:
    """Steady runs with the excitation always on, and +6 kg changes with `auto`, one column per override set."""
    rows = []
    steady, change = [], []
    for extra in columns:
        bench_robust.set_extra([f'{k}={v!r}' for k, v in extra.items()] + ['trajectory.excitation=always'])
        scenarios = bench_robust.steady_scenarios({}, seeds)
        batch = simulate_batch(scenarios)
        steady.append(scored(batch.estimates, batch.true_inertia, [e.time_s >= 20.0 for e in batch.estimates]))
        bench_robust.EXTRA['trajectory.excitation'] = 'auto'
        scenarios, at = bench_robust.change_scenarios(6.0, seeds)
        batch = simulate_batch(scenarios)
        change.append(scored(batch.estimates, batch.true_inertia,
                             [bench_robust.change_settled(e.time_s, a) & (e.time_s >= a)
                              for e, a in zip(batch.estimates, at)]))
    bench_robust.set_extra([])
    rows.append('| default disturbance, excitation always, 0-10 kg | coverage from 20 s | ' + ' | '.join(steady) + ' |')
    rows.append('| +6 kg changes, `auto` | coverage from 10 s after | ' + ' | '.join(change) + ' |')
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=100, help='runs per noisy row (default %(default)s)')
    ap.add_argument('--seed0', type=int, default=5000, help='first seed (default %(default)s)')
    args = ap.parse_args(argv)
    bench_robust.SEED0 = args.seed0
    start = time.perf_counter()
    print(f'== the measured torques\' lead, {LEAD_S * 1e6:.1f} us (seeds {args.seed0}-{args.seed0 + args.seeds - 1})'
          ' ==', flush=True)
    print(f'| case | figure | effort_lead_s 0 | effort_lead_s {LEAD_S * 1e6:.1f} us |')
    print('|---|---|---|---|')
    for row in noise_free_rows(LEADS) + noisy_rows(args.seeds, LEADS):
        print(row, flush=True)
    print(f'\n== the torques formed from the voltage: the current lags them by L / R, '
          f'{MotorParams().inductance_h / MotorParams().resistance_ohm * 1e3:.2f} ms ==', flush=True)
    print('| case | figure | measured torques | formed, no lag (model L 1e-7 H) | formed, lag L / R |')
    print('|---|---|---|---|---|')
    for row in noise_free_rows(VOLTAGE) + noisy_rows(args.seeds, VOLTAGE):
        print(row, flush=True)
    print(f'({time.perf_counter() - start:.1f} s, compile included)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
