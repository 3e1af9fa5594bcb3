"""A robot that is not its model (issue 29): the estimator against a plant made different by `plant.*` parameters.

For each row (a plant mismatch and the joint_states effort setting), seeds FIRST_SEED.. (held out: the
estimator was never tuned on them) at payloads 0, 5 and 10 kg, in batch mode, figure eight, 60 s, the
default disturbance and every other parameter at its default. Prints per payload: the mean payload
error from 20 s (estimate - truth, mean over time and seeds), the J_t error at the end, the time-coverage
of the 95 % interval (share of the estimates from 20 s whose +-1.96 std holds the truth) and the tracking
RMS against the reference.

    .venv/bin/python bench/bench_plant_mismatch.py [--seeds 10] [--duration 60] [--markdown]
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim import kernel as sk

NOMINAL = Scenario()
FIRST_SEED = 2900
PAYLOADS = (0.0, 5.0, 10.0)
FROM_S = 20.0
R_HOT = {'plant.motor.resistance_ohm': 1.25 * NOMINAL.motor.resistance_ohm}
KT_LOW = {'plant.motor.torque_constant_nm_per_a': 0.9 * NOMINAL.motor.torque_constant_nm_per_a}
RADIUS = {'plant.robot.wheel_radius_m': 1.02 * NOMINAL.robot.wheel_radius_m}
NO_EFFORT = {'joint_states.effort': False}
ROWS = [
    ('nominal plant, effort', {}),
    ('nominal plant, no effort', NO_EFFORT),
    ('R_a +25 %, no effort', {**R_HOT, **NO_EFFORT}),
    ('R_a +25 %, effort', R_HOT),
    ('K_t -10 %, effort (model K_t x current)', KT_LOW),
    ('K_t -10 %, no effort', {**KT_LOW, **NO_EFFORT}),
    ('wheel radius +2 %, effort', RADIUS),
]


def _runs(scs: list[Scenario], single: bool) -> tuple[list, np.ndarray]:
    """Estimate logs and tracking RMS of each scenario: one batch, or (--single) one offline run each."""
    if not single:
        batch = simulate_batch(scs)
        return batch.estimates, batch.tracking_rms_m
    logs = [simulate(sc, log_steps=False) for sc in scs]
    rms = [math.sqrt(log.scenario['summary_raw'][sk.S_SUMSQ] / (log.scenario['steps'] + 1)) for log in logs]
    return [log.estimates for log in logs], np.array(rms)


def study(overrides: dict, seeds: int, duration_s: float, single: bool = False) -> dict[float, dict[str, float]]:
    """Figures per payload of one row (one batch of payloads x seeds)."""
    base = NOMINAL.with_overrides({**overrides, 'sim.duration_s': duration_s})
    scs = [base.with_overrides({'payload.mass_kg': kg, 'disturbance.seed': FIRST_SEED + s})
           for kg in PAYLOADS for s in range(seeds)]
    estimates, rms = _runs(scs, single)
    rows: dict[float, dict[str, list[float]]] = {kg: {'pay': [], 'jt': [], 'cov': [], 'rms': []} for kg in PAYLOADS}
    for i, (sc, est) in enumerate(zip(scs, estimates)):
        truth = sc.plant().mass_properties()
        late = est.time_s >= min(FROM_S, 0.5 * duration_s)
        err = est.payload_kg[late] - sc.payload.mass_kg
        out = rows[sc.payload.mass_kg]
        out['pay'].append(float(np.mean(err)))
        out['jt'].append(float(est.inertia_kg_m2[-1] / truth.inertia_p_kg_m2 - 1.0))
        out['cov'].append(float(np.mean(np.abs(err) <= 1.96 * est.mass_std_kg[late])))
        out['rms'].append(float(rms[i]))
    return {kg: {k: float(np.mean(v)) for k, v in fig.items()} for kg, fig in rows.items()}


def main(argv: list[str] | None = None) -> int:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=10, help='seeds per payload and row (default 10)')
    parser.add_argument('--duration', type=float, default=60.0, help='run length, s (default 60)')
    parser.add_argument('--markdown', action='store_true', help='a markdown table')
    parser.add_argument('--single', action='store_true', help='one offline run per robot instead of batch mode '
                        '(the same figures: batch runs equal single runs)')
    args = parser.parse_args(argv)
    head = ('row', 'payload error kg (0 / 5 / 10)', 'J_t error (0 / 5 / 10)', '95 % coverage (0 / 5 / 10)',
            'tracking RMS m')
    if args.markdown:
        print('| ' + ' | '.join(head) + ' |')
        print('|' + '---|' * len(head))
    else:
        print(' ; '.join(head))
    for name, overrides in ROWS:
        fig = study(overrides, args.seeds, args.duration, args.single)
        cells = (name,
                 ' / '.join(f'{fig[kg]["pay"]:+.2f}' for kg in PAYLOADS),
                 ' / '.join(f'{100 * fig[kg]["jt"]:+.0f} %' for kg in PAYLOADS),
                 ' / '.join(f'{100 * fig[kg]["cov"]:.0f} %' for kg in PAYLOADS),
                 f'{np.mean([fig[kg]["rms"] for kg in PAYLOADS]):.3f}')
        print(('| ' + ' | '.join(cells) + ' |') if args.markdown else ' ; '.join(cells))
        sys.stdout.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main())
