"""Feedforward none / nominal / adaptive over payloads and seeds (issue 9). Prints markdown tables.

- tracking RMS (batch mode, default disturbance) for the 60 s and 45 s eights with payloads at 0.1 m
  behind the axle, robust and paper estimators: mean and worst over seeds, and the worst ratio to `none`
  on the same seed;
- a payload change 0 -> 15 kg at 30 s (`payload.changes`, the offline loop whose estimate feed is the
  live controller's, sim/feed.py): total RMS and the worst 5 s window against `none`, per seed for the
  first few and summed up over all;
- time scaling: the 30 s eight and the paper's eight at gear 51;
- the robust estimator's targets with adaptive feedforward;
- cost: the offline 60 s run with adaptive feedforward against none, measured in this run.

    .venv/bin/python bench/bench_adaptive.py [--seeds N] [--change-seeds N] [--tables tracking,change,...]
        [--payloads 0,5,10,15] [--estimators robust,paper]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import summarise

MODES = ('none', 'nominal', 'adaptive')
TABLES = ('tracking', 'change', 'scaling', 'estimator', 'cost')


def tracking_table(seeds: int, payloads: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0),
                   estimators: tuple[str, ...] = ('robust', 'paper')) -> None:
    """Tracking RMS per payload, estimator and eight period."""
    print('| eight | estimator | payload | none mean / worst (mm) | nominal mean / worst | adaptive mean / worst '
          '| adaptive / none worst (mean) |')
    print('|---|---|---|---|---|---|---|')
    worst: list[str] = []
    for period in (60.0, 45.0):
        for estimator in estimators:
            for payload in payloads:
                rms = {}
                for mode in MODES:
                    scs = [Scenario().with_overrides({
                        'controller.feedforward': mode, 'payload.mass_kg': payload, 'payload.com_x_m': -0.1,
                        'trajectory.period_s': period, 'estimator.mode': estimator, 'disturbance.seed': s})
                        for s in range(seeds)]
                    rms[mode] = simulate_batch(scs).tracking_rms_m * 1e3
                ratio = rms['adaptive'] / rms['none']
                cells = ' | '.join(f'{rms[m].mean():.2f} / {rms[m].max():.2f}' for m in MODES)
                print(f'| {period:.0f} s | {estimator} | {payload:.0f} kg | {cells} | '
                      f'{ratio.max():.2f} ({ratio.mean():.2f}) |', flush=True)
                worst.append(f'{period:.0f} s {estimator} {payload:.0f} kg: ' + ', '.join(
                    f'seed {i} {ratio[i]:.2f}' for i in np.argsort(ratio)[::-1][:3]))
    print('\nworst seeds (adaptive / none):\n' + '\n'.join(f'- {w}' for w in worst))


def _window_rms(log, window_s: float = 5.0) -> tuple[float, np.ndarray]:
    """Tracking RMS of a run and per consecutive window of `window_s` (the last partial one left out)."""
    err = np.hypot(log.true_state[:, 0] - log.ref_pose[:, 0], log.true_state[:, 1] - log.ref_pose[:, 1])
    n = int(round(window_s / log.period_s))
    full = (len(err) - 1) // n
    return float(np.sqrt(np.mean(err**2))), np.sqrt(np.mean(err[1 : 1 + full * n].reshape(full, n) ** 2, axis=1))


def change_table(seeds: int, shown: int = 4) -> None:
    """Payload 0 -> 15 kg at 30 s of a 60 s eight (robust estimator): per seed for the first `shown`."""
    print('\n| seed | none RMS (mm) | nominal RMS | adaptive RMS | worst 5 s window adaptive / none | '
          'worst 5 s window nominal / none |')
    print('|---|---|---|---|---|---|')
    worst, total, failed = [], [], []
    for seed in range(seeds):
        runs = {m: _window_rms(simulate(Scenario().with_overrides({
            'controller.feedforward': m, 'disturbance.seed': seed, 'payload.changes': '30:15'}))) for m in MODES}
        ratio = runs['adaptive'][1] / runs['none'][1]
        worst.append(float(ratio.max()))
        total.append(runs['adaptive'][0] / runs['none'][0])
        if ratio.max() > 1.10:
            failed.append(f'seed {seed} {ratio.max():.2f} in window {int(np.argmax(ratio)) + 1} of {len(ratio)}')
        if seed < shown:
            print(f"| {seed} | {1e3 * runs['none'][0]:.2f} | {1e3 * runs['nominal'][0]:.2f} | "
                  f"{1e3 * runs['adaptive'][0]:.2f} | {ratio.max():.2f} | "
                  f"{np.max(runs['nominal'][1] / runs['none'][1]):.2f} |", flush=True)
    w = np.array(worst)
    print(f'\n{seeds} seeds: every 5 s window within 1.10x of none on {int(np.sum(w <= 1.10))}; worst window '
          f'{w.max():.2f} (median {np.median(w):.2f}); whole run adaptive / none {min(total):.2f}-{max(total):.2f}'
          + (f"; over 1.10: {', '.join(failed)}" if failed else ''))


def scaling_table(seeds: int) -> None:
    """Infeasible references slowed down by trajectory.time_scaling auto."""
    print('\n| reference | stretch | feedforward | tracking RMS of the scaled reference, worst (mm) | '
          'saturated steps, worst |')
    print('|---|---|---|---|---|')
    for label, ov in (('30 s eight', {'trajectory.period_s': 30.0}), ('60 s eight, gear 51', {'motor.gear_ratio': 51.0})):
        for mode in ('none', 'adaptive'):
            scs = [Scenario().with_overrides({**ov, 'controller.feedforward': mode, 'payload.mass_kg': 10.0,
                                              'disturbance.seed': s}) for s in range(seeds)]
            res = simulate_batch(scs)
            print(f'| {label} | {res.reference_time_stretch:.3f} | {mode} | {1e3 * res.tracking_rms_m.max():.2f} | '
                  f'{100 * res.saturated_share.max():.2f} % |', flush=True)
        off = summarise(simulate(Scenario().with_overrides({**ov, 'trajectory.time_scaling': 'off'})), 12.0)
        print(f"| {label}, time_scaling off | 1.000 | none | {1e3 * off['tracking_rms_m']:.0f} | "
              f"{100 * off['saturated_share']:.2f} % |")


def estimator_table(seeds: int) -> None:
    """The robust estimator's default-disturbance targets, with the PI alone and with adaptive feedforward."""
    print('\n| feedforward | worst payload error 20-60 s (target 0.5 kg) | worst J_t error at 60 s (target 20 %) '
          '| payload inside its 95 % interval at 60 s (target >= 90 %) |')
    print('|---|---|---|---|')
    for mode in ('none', 'adaptive'):
        scs = [Scenario().with_overrides({'controller.feedforward': mode, 'payload.mass_kg': p, 'disturbance.seed': s})
               for p in (0.0, 5.0, 10.0) for s in range(seeds)]
        res = simulate_batch(scs)
        worst_pl, worst_j, inside = 0.0, 0.0, 0
        for sc, est in zip(res.scenarios, res.estimates):
            truth = sc.plant().mass_properties()
            late = est.time_s >= 20.0
            worst_pl = max(worst_pl, float(np.max(np.abs(est.payload_kg[late] - sc.payload.mass_kg))))
            worst_j = max(worst_j, abs(float(est.inertia_kg_m2[-1]) / truth.inertia_p_kg_m2 - 1.0))
            inside += abs(float(est.payload_kg[-1]) - sc.payload.mass_kg) <= 1.96 * float(est.mass_std_kg[-1])
        print(f'| {mode} | {worst_pl:.2f} kg | {100 * worst_j:.0f} % | {inside}/{len(scs)} |', flush=True)


def cost() -> None:
    """Offline 60 s run (robust estimator, no step log kept aside) with and without adaptive feedforward.

    The two are timed in turns, 9 rounds, so a load that comes and goes on a shared machine falls on both.
    """
    scs = {mode: Scenario().with_overrides({'controller.feedforward': mode, 'payload.mass_kg': 10.0})
           for mode in ('none', 'adaptive')}
    times: dict[str, list[float]] = {mode: [] for mode in scs}
    for sc in scs.values():
        simulate(sc)  # compiled before timing
    for _ in range(9):
        for mode, sc in scs.items():
            start = time.perf_counter()
            simulate(sc)
            times[mode].append(time.perf_counter() - start)
    base, adaptive = statistics.median(times['none']), statistics.median(times['adaptive'])
    best_base, best_adaptive = min(times['none']), min(times['adaptive'])
    print(f'\noffline 60 s run: none {base:.4f} s, adaptive {adaptive:.4f} s, ratio {adaptive / base:.2f} '
          f'(target <= 1.20; medians of 9 rounds timed in turns); fastest of each {best_base:.4f} s, '
          f'{best_adaptive:.4f} s, ratio {best_adaptive / best_base:.2f}')


def main() -> None:
    """Run every table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seeds', type=int, default=10)
    parser.add_argument('--change-seeds', type=int, default=12)
    parser.add_argument('--tables', default=','.join(TABLES),
                        help=f'comma-separated subset of {",".join(TABLES)} (default: all)')
    parser.add_argument('--payloads', default='0,5,10,15', help='tracking table: payloads in kg (default %(default)s)')
    parser.add_argument('--estimators', default='robust,paper', help='tracking table: estimator modes (default %(default)s)')
    args = parser.parse_args()
    try:
        payloads = tuple(float(p) for p in args.payloads.split(','))
    except ValueError:
        parser.exit(2, f'--payloads: not a comma-separated list of numbers: {args.payloads!r}\n')
    estimators = tuple(e.strip() for e in args.estimators.split(',') if e.strip())
    if not estimators or any(e not in ('robust', 'paper') for e in estimators):
        parser.exit(2, f'--estimators: choose from robust,paper: {args.estimators!r}\n')
    chosen = [t.strip() for t in args.tables.split(',') if t.strip()]
    unknown = [t for t in chosen if t not in TABLES]
    if unknown:
        parser.exit(2, f'--tables: unknown table {unknown[0]!r}, choose from {",".join(TABLES)}\n')
    runs = {'tracking': lambda: tracking_table(args.seeds, payloads, estimators), 'change': lambda: change_table(args.change_seeds),
            'scaling': lambda: scaling_table(args.seeds), 'estimator': lambda: estimator_table(args.seeds),
            'cost': cost}
    for table in TABLES:
        if table in chosen:
            runs[table]()


if __name__ == '__main__':
    main()
