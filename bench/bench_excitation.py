"""Excitation on demand (trajectory.excitation auto against off) on held-out seeds: accuracy, tracking cost, time on.

Runs: seeds first_seed + i (held out: not the seeds the defaults were chosen on), payload 10 (i mod 11) / 10 kg,
the default 60 s eight, robust estimator. Cases: disturbance.std_nm 0.1 and the default disturbance, each with
the excitation off, auto (the defaults: v only), auto with w at 0.1 rad/s, always (v only) and always with w, the
same seeds in each. Per row:
* within: share of runs whose payload estimate is within +-0.5 kg of the truth at every 0.1 s sample from 20 s;
* tracking RMS (mm) and its difference to the same seed without excitation (mean, 95th percentile and
  largest over the seeds; the target is at most +1.5 mm);
* excitation_active_s (gate over 0.5) over the run, and the share of the run after 10 s it is active (the
  target at the default disturbance is under 15 %);
* the warm cost of one 60 s run with step logs (`simulate`), off and auto.
* changes: payload changes the estimator detected per run, on average (without --change-kg: false changes).
With --change-kg K: at --change-at T s the payload changes by +K kg (by -K kg on odd seeds whose payload is at
least K), and `within` counts from T + --after s (5 by default).
Prints a Markdown table and the command. The defaults (100 seeds per row, 400 runs) take a few minutes warm.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from evarobot_lowlevel.sim import kernel as sk
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper, simulate
from evarobot_lowlevel.sim.summary import truth_at

CASES = {'std 0.1 N m': {'disturbance.std_nm': 0.1}, 'default': {}}
# Rows per case: the first is the baseline the others are compared with, seed by seed.
W_ON = {'trajectory.excitation_w_radps': 0.1}  # the w channel on (default 0: v only)
VARIANTS = {'off': {'trajectory.excitation': 'off'}, 'auto': {'trajectory.excitation': 'auto'},
            'auto, w 0.1 rad/s': {'trajectory.excitation': 'auto', **W_ON},
            'always': {'trajectory.excitation': 'always'},
            'always, w 0.1 rad/s': {'trajectory.excitation': 'always', **W_ON}}
WITHIN_KG = 0.5
FROM_S = 20.0
SAMPLE_S = 0.1
AFTER_S = 10.0  # active share counted after this
OVER_SHARE = 0.15  # the issue's bound on the share of a run after AFTER_S that `auto` is active


def one_run(sc: Scenario, from_s: float = FROM_S) -> dict[str, float]:
    """One run: within +-0.5 kg at every 0.1 s sample from `from_s`, tracking RMS (m), active s, active s after 10 s."""
    run = Stepper(sc, log_steps=False)
    run.advance(int(round(AFTER_S / sc.sim.control_period_s)))
    active_before = run.summary[sk.S_EXC_STEPS]
    run.advance(run.steps + 1)
    log = run.log()
    est = log.estimates
    ticks = np.round(est.time_s / SAMPLE_S, 6)
    mask = (est.time_s >= from_s - 1e-9) & (ticks == np.round(ticks))
    err = np.abs(est.payload_kg[mask] - truth_at(log.true_inertia, est.time_s[mask]))
    h = sc.sim.control_period_s
    return {'within': float(np.all(err <= WITHIN_KG)), 'changes': float(est.changes[-1]),
            'rms_m': float(np.sqrt(run.summary[sk.S_SUMSQ] / (run.steps + 1))),
            'active_s': float(run.summary[sk.S_EXC_STEPS] * h),
            'active_after_s': float((run.summary[sk.S_EXC_STEPS] - active_before) * h)}


def warm_cost_s(overrides: dict, repeats: int = 3) -> float:
    """Best wall time of one default 60 s run with step logs (compiled beforehand)."""
    sc = Scenario().with_overrides(overrides)
    simulate(sc.with_overrides({'sim.duration_s': 0.1}))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(sc)
        best = min(best, time.perf_counter() - t0)
    return float(best)


def main(argv: list[str] | None = None) -> int:
    """Run the cases, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=100, help='runs per row')
    parser.add_argument('--first-seed', type=int, default=8000, help='first seed (held out)')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='a parameter of every run (repeatable; the rows\' own settings win)')
    parser.add_argument('--change-kg', type=float, default=0.0, metavar='KG',
                        help='a payload change of +-KG kg at --change-at (0: none)')
    parser.add_argument('--change-at', type=float, default=30.0, metavar='S', help='time of the change')
    parser.add_argument('--from', dest='from_s', type=float, default=FROM_S, metavar='S',
                        help='without --change-kg: within counts from this time')
    parser.add_argument('--after', type=float, default=5.0, metavar='S',
                        help='with --change-kg: within counts from this long after the change')
    args = parser.parse_args(argv)
    from_s = args.change_at + args.after if args.change_kg else args.from_s
    common = Scenario().with_overrides(dict(item.split('=', 1) for item in args.set))
    t0 = time.perf_counter()
    rows, over = [], []
    for case, overrides in CASES.items():
        res: dict[str, list[dict[str, float]]] = {}
        for mode, variant in VARIANTS.items():
            res[mode] = []
            for i in range(args.seeds):
                payload_kg = 10.0 * (i % 11) / 10.0
                change = {}
                if args.change_kg:
                    sign = -1.0 if i % 2 and payload_kg >= args.change_kg else 1.0
                    change = {'payload.changes': f'{args.change_at:g}:{payload_kg + sign * args.change_kg:g}'}
                sc = common.with_overrides({**overrides, **variant, **change, 'disturbance.seed': args.first_seed + i,
                                            'payload.mass_kg': payload_kg})
                res[mode].append(one_run(sc, from_s))
        base = np.array([r['rms_m'] for r in res['off']])
        for mode in VARIANTS:
            rs = res[mode]
            rms = np.array([r['rms_m'] for r in rs])
            diff = 1e3 * (rms - base)
            after = np.array([r['active_after_s'] for r in rs]) / (60.0 - AFTER_S)
            rows.append((case, mode, len(rs), 100.0 * np.mean([r['within'] for r in rs]), 1e3 * np.mean(rms),
                         '-' if mode == 'off' else f'{np.mean(diff):+.2f} / {np.percentile(diff, 95):+.2f} / '
                         f'{np.max(diff):+.2f}',
                         np.mean([r['active_s'] for r in rs]), 100.0 * np.mean(after), 100.0 * np.max(after),
                         np.mean([r['changes'] for r in rs])))
            if mode != 'off' and 'always' not in mode:
                over.append(f'{case} {mode} {int(np.sum(after >= OVER_SHARE))} of {len(rs)}')
    cost = {mode: warm_cost_s(common.to_flat() | VARIANTS[mode]) for mode in ('off', 'auto')}
    sets = ''.join(f' --set {item}' for item in args.set)
    if args.change_kg:
        sets += f' --change-kg {args.change_kg:g} --change-at {args.change_at:g}'
        sets += f' --after {args.after:g}' if args.after != 5.0 else ''
    elif args.from_s != FROM_S:
        sets += f' --from {args.from_s:g}'
    print(f'`python bench/bench_excitation.py --seeds {args.seeds} --first-seed {args.first_seed}{sets}` '
          f'(within from {from_s:g} s; seeds {args.first_seed}-{args.first_seed + args.seeds - 1}, payload 0-10 kg, 60 s eight, robust)\n')
    print(f'| disturbance | excitation | runs | within +-0.5 kg from {from_s:g} s (% of runs) | tracking RMS (mm) | '
          'RMS - off, same seed: mean / 95th pct / max (mm) | active (s) | active after 10 s: mean / max (%) | '
          'changes per run |')
    print('|---|---|---|---|---|---|---|---|---|')
    for case, mode, n, within, rms, diff, active, after_mean, after_max, changes in rows:
        print(f'| {case} | {mode} | {n} | {within:.0f} | {rms:.3f} | {diff} | {active:.1f} | '
              f'{after_mean:.1f} / {after_max:.1f} | {changes:.2f} |')
    print(f'\nRuns active at least {100 * OVER_SHARE:.0f} % of the run after {AFTER_S:g} s: ' + '; '.join(over) + '.')
    print(f'\nOne 60 s run with step logs, warm: off {cost["off"]:.3f} s, auto {cost["auto"]:.3f} s. '
          f'Bench wall time {time.perf_counter() - t0:.0f} s.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
