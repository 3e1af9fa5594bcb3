"""Study of the robust estimator on rough floors, slow trajectories and payload changes (issue 8).

Every case x 100 seeds in batch mode, payloads spread over 0-10 kg; prints the table of docs/studies/robust.md.
Settled samples: at least 20 s after the start (30 s for the slow eight) and 10 s after every change.
Changes come at 20, 25, 30 and 35 s in turn (the eight excites the mass differently at each).
Then the cost: the 60 s offline run, warm, beside the same run with the change test off.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import FALSE_CHANGE_S, payload_figures, truth_at
from run import timed  # bench/run.py, the same folder

SEEDS = 100
SEED0 = 5000  # seeds other than the tests'

# name: overrides, settled from (s), tolerance (kg)
STEADY = {
    'default (0.05 N m, held 10 ms)': ({}, 20.0, 0.5),
    'std 0.1 N m': ({'disturbance.std_nm': 0.1}, 20.0, 0.5),
    'held 50 ms': ({'disturbance.sample_time_s': 0.05}, 20.0, 0.5),
    'eight, 120 s period': ({'trajectory.period_s': 120.0}, 30.0, 0.5),
    'std 0.2 N m': ({'disturbance.std_nm': 0.2}, 20.0, 1.0),
    'held 200 ms': ({'disturbance.sample_time_s': 0.2}, 20.0, 1.0),
}
# name: step (kg, sign gives the direction), within (s) of the change
CHANGES = {
    '+1 kg': (1.0, 10.0),
    '-1 kg': (-1.0, 10.0),
    '+3 kg': (3.0, 5.0),
    '-3 kg': (-3.0, 5.0),
    '+6 kg': (6.0, 5.0),
    '-6 kg': (-6.0, 5.0),
}
CHANGE_TIMES_S = (20.0, 25.0, 30.0, 35.0)  # run i changes at CHANGE_TIMES_S[i % 4] (payloads cycle by 11)


EXTRA: dict = {}  # --set overrides, applied to every scenario


def set_extra(items: list[str]) -> None:
    """EXTRA from --set KEY=VALUE items, and nothing else (a second main() in one process starts afresh)."""
    EXTRA.clear()
    for item in items:
        key, _, value = item.partition('=')
        EXTRA[key] = {'true': True, 'false': False}.get(value.lower(), value)


def steady_scenarios(overrides: dict, seeds: int | None = None) -> list[Scenario]:
    """The runs of one steady case: seeds SEED0 on, payloads 0-10 kg in steps of 1 kg (cycling by 11)."""
    count = SEEDS if seeds is None else seeds
    return [Scenario().with_overrides({**EXTRA, **overrides, 'payload.mass_kg': 10.0 * (i % 11) / 10,
                                       'disturbance.seed': SEED0 + i}) for i in range(count)]


def change_scenarios(step: float, seeds: int | None = None) -> tuple[list[Scenario], list[float]]:
    """The runs of one change case and their change times (s): the payload changes by `step` at
    CHANGE_TIMES_S in turn, from payloads spread over what keeps both sides within 0-10 kg."""
    lo, hi = (0.0, 10.0 - step) if step > 0 else (-step, 10.0)
    count = SEEDS if seeds is None else seeds
    payloads = [lo + (hi - lo) * (i % 11) / 10 for i in range(count)]
    at = [CHANGE_TIMES_S[i % len(CHANGE_TIMES_S)] for i in range(count)]
    scenarios = [Scenario().with_overrides({**EXTRA, 'payload.mass_kg': p, 'payload.changes': f'{at[i]}:{p + step}',
                                            'disturbance.seed': SEED0 + i}) for i, p in enumerate(payloads)]
    return scenarios, at


def change_settled(time_s: np.ndarray, change_at_s: float) -> np.ndarray:
    """The settled samples of a change run: from 20 s until the change, and from 10 s after it."""
    return (time_s >= change_at_s + 10.0) | ((time_s >= 20.0) & (time_s < change_at_s))


def steady_row(name: str, overrides: dict, from_s: float, tol: float) -> str:
    """One table row: constant payload."""
    scenarios = steady_scenarios(overrides)
    batch = simulate_batch(scenarios)
    ok, worst, false, inside, total, prior, j_worst = 0, 0.0, 0, 0, 0, 0, 0.0
    for sc, est, truth in zip(scenarios, batch.estimates, batch.true_inertia):
        late = est.time_s >= from_s
        err = np.abs(est.payload_kg - sc.payload.mass_kg)[late]
        ok += bool(err.max() <= tol)
        worst = max(worst, float(err.max()))
        false += payload_figures(est, truth)['false_changes']
        inside += int(np.sum(err <= 1.96 * est.mass_std_kg[late]))
        total += len(err)
        prior += bool(sc.payload.mass_kg >= 1.0 and np.any(est.payload_kg[late] < 0.25 * sc.payload.mass_kg))
        j_worst = max(j_worst, abs(est.inertia_kg_m2[-1] / truth[-1].inertia_kg_m2 - 1.0))
    return (f'| {name} | {ok}/{SEEDS} within ±{tol:g} kg from {from_s:g} s | {worst:.2f} | {false} | '
            f'{100 * inside / total:.1f} % | {prior} | {100 * j_worst:.0f} % |')


def change_row(name: str, step: float, within_s: float) -> str:
    """One table row: the payload changes by `step` at 20-35 s of 60 s (CHANGE_TIMES_S in turn)."""
    scenarios, at = change_scenarios(step)
    batch = simulate_batch(scenarios)
    ok, final_ok, detected, late, false, worst_final, inside, total, times = 0, 0, 0, 0, 0, 0.0, 0, 0, []
    for change_at, est, truth in zip(at, batch.estimates, batch.true_inertia):
        err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
        after = est.time_s >= change_at
        ok += bool(err[est.time_s >= change_at + within_s].max() <= 0.5)
        final_ok += bool(err[-1] <= 0.3)
        worst_final = max(worst_final, float(err[-1]))
        bad = np.nonzero(after & (err > 0.5))[0]
        times.append(float(est.time_s[bad[-1]] - change_at + 0.1) if len(bad) else 0.0)
        fig = payload_figures(est, truth)
        detected += bool(fig['changes_detected'] - fig['false_changes'] >= 1)
        # The summary counts a detection more than FALSE_CHANGE_S after the change as false; here one
        # after it (the change found late, by the drift alarm or a slow decision) is told apart.
        late_here = sum(1 for t in fig['change_times_s'] if t - change_at > FALSE_CHANGE_S)
        late += bool(late_here and fig['changes_detected'] == fig['false_changes'])
        false += fig['false_changes'] - late_here
        mask = change_settled(est.time_s, change_at)
        inside += int(np.sum(err[mask] <= 1.96 * est.mass_std_kg[mask]))
        total += int(np.sum(mask))
    return (f'| {name} | {ok}/{SEEDS} within ±0.5 kg from {within_s:g} s after | '
            f'{np.median(times):.1f} / {np.percentile(times, 95):.1f} s | {final_ok}/{SEEDS} (worst {worst_final:.2f}) | '
            f'{detected}/{SEEDS} | {late}/{SEEDS} | {false} | {100 * inside / total:.1f} % |')




def main(argv: list[str] | None = None) -> int:
    """Print the study's tables and the cost."""
    global SEEDS, SEED0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=SEEDS, help='seeds per case (default %(default)s)')
    ap.add_argument('--seed0', type=int, default=SEED0, help='first seed (default %(default)s)')
    ap.add_argument('--only', choices=('steady', 'changes', 'cost'), help='one part of the study')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='scenario override for every run, e.g. estimator.robust.change.carry=false (repeatable)')
    args = ap.parse_args(argv)
    SEEDS, SEED0 = args.seeds, args.seed0
    set_extra(args.set)
    start = time.perf_counter()
    simulate_batch([Scenario().with_overrides({'sim.duration_s': 1.0})])  # compile
    print(f'== robust estimator, {SEEDS} seeds per case (seeds {SEED0}-{SEED0 + SEEDS - 1}), payloads 0-10 kg ==')
    print('| case | target | worst settled \\|err\\| (kg) | false changes | time-coverage of the 95 % interval '
          '| runs near the prior | worst J_t error at 60 s |')
    print('|---|---|---|---|---|---|---|')
    for name, (overrides, from_s, tol) in STEADY.items():
        if args.only in (None, 'steady'):
            print(steady_row(name, overrides, from_s, tol), flush=True)
    print()
    print('| change at 20, 25, 30, 35 s | target | time to stay within ±0.5 kg (median / 95th) | final error <= 0.3 kg | detected '
          f'| found later | false changes (before it) | time-coverage |')
    print('|---|---|---|---|---|---|---|---|')
    for name, (step, within_s) in CHANGES.items():
        if args.only in (None, 'changes'):
            print(change_row(name, step, within_s), flush=True)
    print(f'({time.perf_counter() - start:.1f} s for the study, compile included)')
    if args.only not in (None, 'cost'):
        return 0
    print('== cost: 60 s offline run (10 kg), warm ==')
    base = Scenario().with_overrides({'payload.mass_kg': 10.0})
    off = base.with_overrides({'estimator.robust.change.threshold': 0.0})
    simulate(base)
    t_on, t_off = timed(lambda: simulate(base)), timed(lambda: simulate(off))
    print(f'  {t_on:.4f} s (target <= 0.05 s); change test off {t_off:.4f} s: ratio {t_on / t_off:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
