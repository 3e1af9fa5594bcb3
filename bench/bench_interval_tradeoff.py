"""The interval targets of issue 30 against each other: steady half-width beside the coverage after small changes.

The bound's targets ask two things of one payload interval: on steady runs a median 95 % half-width at most
1.1 x 1.96 x the oracle's spread (`bench_robust_bound`), and after every change a coverage of 93-98 % of the
settled samples. What widens the interval after a 1 kg change, which raises no alarm, is the drift check
(`estimation/robust/drift.py`): it compares the estimate with the last `robust.drift.memory_s` of data and
widens by the share pi = max(0, 1 - k / W) of the recent hypothesis, k = `robust.drift.threshold`. A steady
run's W is not zero either, so the same check widens steady intervals. This bench sweeps k (and the check
off) and scores every setting as `bench_robust_bound` does, on the same seeds: the steady cases' median
half-width over the oracle's spread at the efficiency times, every case's coverage, and the targets met.

The oracle's spread is computed once per steady case with the default settings (it depends on the
reference and the draws, not on the estimator); the estimator runs in batch mode per setting.

    python bench/bench_interval_tradeoff.py [--seeds 100] [--seed0 5000] [--thresholds 1.0,1.2,2,3,5,8]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_robust as study  # noqa: E402 (the study's cases and seeds)
import bench_robust_bound as bound  # noqa: E402 (the oracle and the targets' constants)

from evarobot_lowlevel.estimation.model import robust_constants  # noqa: E402
from evarobot_lowlevel.estimation.robust import layout  # noqa: E402
from evarobot_lowlevel.estimation.robust.estimator import covariance, output  # noqa: E402
from evarobot_lowlevel.sim.batch import simulate_batch  # noqa: E402
from evarobot_lowlevel.sim.params import Scenario  # noqa: E402
from evarobot_lowlevel.sim.run import Stepper  # noqa: E402
from evarobot_lowlevel.sim.summary import truth_at  # noqa: E402

STEADY = ('default (0.05 N m, held 10 ms)', 'std 0.1 N m', bound.SLOW, 'std 0.2 N m')
CHANGES = ('+1 kg', '-1 kg', '+3 kg', '-3 kg', '+6 kg', '-6 kg')


def steady_overrides(name: str) -> dict:
    """The study's overrides of a steady case (the slow eight run for 120 s, as the bound bench runs it)."""
    overrides = dict(study.STEADY[name][0])
    if name == bound.SLOW:
        overrides['sim.duration_s'] = 120.0
    return overrides


def oracle_spreads(seeds: int) -> dict[str, dict[float, float]]:
    """Per steady case: the oracle's spread (RMS over runs of s(T), kg) at each efficiency time."""
    out = {}
    for name in STEADY:
        scenarios = study.steady_scenarios(steady_overrides(name), seeds)
        at_s = bound.EFFICIENCY_AT_S.get(name, bound.DEFAULT_AT_S)
        spreads = np.array([bound.oracle(bound.holds(sc), 0.0, np.array(at_s))[1] for sc in scenarios])
        out[name] = {t: float(np.sqrt(np.mean(spreads[:, i] ** 2))) for i, t in enumerate(at_s)}
        print(f'  oracle {name}: ' + ', '.join(f'{t:g} s {s:.3f} kg' for t, s in out[name].items()),
              file=sys.stderr, flush=True)
    return out


def coverage(estimates, truths, masks) -> float:
    """% of the masked samples whose 95 % interval holds the truth, pooled over runs (`bound.pooled_coverage`)."""
    err = np.array([est.payload_kg - truth_at(truth, est.time_s) for est, truth in zip(estimates, truths)])
    half = np.array([1.96 * est.mass_std_kg for est in estimates])
    return bound.pooled_coverage(err, half, np.array(masks))


def score(setting: dict, seeds: int, spreads: dict[str, dict[float, float]]) -> dict[str, object]:
    """One setting's figures: per steady case coverage and half-width ratios, per change case coverage."""
    study.EXTRA.clear()
    study.EXTRA.update(setting)
    row: dict[str, object] = {}
    for name in STEADY:
        scenarios = study.steady_scenarios(steady_overrides(name), seeds)
        batch = simulate_batch(scenarios)
        times = batch.estimates[0].time_s
        settled = [(times >= study.STEADY[name][1]) & (times <= bound.STUDY_END_S + 1e-9)] * seeds
        ratios = []
        for t, s in spreads[name].items():  # median 95 % half-width / (1.96 s) = median std / s
            k = bound.nearest(times, t)
            ratios.append(float(np.median([e.mass_std_kg[k] for e in batch.estimates])) / s)
        row[name] = (coverage(batch.estimates, batch.true_inertia, settled), ratios)
    for name in CHANGES:
        scenarios, at = study.change_scenarios(study.CHANGES[name][0], seeds)
        batch = simulate_batch(scenarios)
        times = batch.estimates[0].time_s
        masks = [study.change_settled(times, a) & (times <= bound.STUDY_END_S + 1e-9) for a in at]
        row[name] = coverage(batch.estimates, batch.true_inertia, masks)
    study.EXTRA.clear()
    return row


def table(rows: list[tuple[str, dict]]) -> int:
    """Print one line per setting; returns the fewest targets missed by any setting."""
    lo, hi = bound.COVERAGE
    head = ['setting'] + [f'{n}: coverage; half-width / 1.96 s' for n in STEADY] + [f'{n} coverage' for n in CHANGES]
    print('| ' + ' | '.join(head + ['targets missed']) + ' |')
    print('|' + '---|' * (len(head) + 1))
    fewest = 10**6
    for label, row in rows:
        cells, missed = [label], 0
        for name in STEADY:
            cov, ratios = row[name]
            missed += not lo <= cov <= hi
            missed += sum(r > bound.EFFICIENCY for r in ratios)
            cells.append(f'{cov:.1f} %; ' + ' / '.join(f'{r:.2f}' for r in ratios))
        for name in CHANGES:
            cov = row[name]
            missed += not lo <= cov <= hi
            cells.append(f'{cov:.1f} %')
        fewest = min(fewest, missed)
        print('| ' + ' | '.join(cells + [str(missed)]) + ' |', flush=True)
    return fewest


def decompose(name: str, seeds: int) -> None:
    """Where a steady case's c_m standard deviation comes from, at its efficiency times (v-equation rows).

    Per run: the published std against the same row's covariance with the long-run variance factor set to 1,
    without the nominal prior's variance term (A^-1 Lambda Sigma Lambda A^-T, Sigma the pull the data show),
    and before the drift check's widening (rows after a change that carried information have no such term and are left out of its
    column); printed as the median share of the std each accounts for (the drift check: in how many runs it
    widens, and the median share where it does), and the median factor itself for the light (0-1 kg) and
    heavy (9-10 kg) payloads.
    """
    at_s = bound.EFFICIENCY_AT_S.get(name, bound.DEFAULT_AT_S)
    shares = {t: [] for t in at_s}
    lrv = {t: ([], []) for t in at_s}
    v0 = layout.BS_SIZE
    for sc in study.steady_scenarios(steady_overrides(name), seeds):
        run = Stepper(sc, log_steps=False)
        run.advance(run.steps + 1)
        snaps = run.est_log
        rc = robust_constants(sc.estimator, sc.estimator_model())
        no_prior = rc.copy()
        no_prior[layout.RC_EQ_V + layout.EQ_PRIOR_VAR : layout.RC_EQ_V + layout.EQ_PRIOR_VAR + 3] = 0.0
        times = np.arange(len(snaps)) * run.prep.est_every * sc.sim.control_period_s
        for t in at_s:
            k = bound.nearest(times, t)
            row = snaps[k, v0 : v0 + layout.ES_SNAP].copy()
            published = output(snaps[k : k + 1], rc)[2][0, 8]
            own = covariance(row, rc, layout.RC_EQ_V)[0, 8]
            white = row.copy()
            white[layout.ES_LRV_OUT] = 1.0  # the published covariance's factor
            # after a change that carried information the prior enters the GMM normal matrix, not as a term
            prior_free = np.nan if row[layout.ES_GMM] > 0.0 else covariance(row, no_prior, layout.RC_EQ_V)[0, 8]
            parts = (covariance(white, rc, layout.RC_EQ_V)[0, 8], prior_free)
            shares[t].append([1.0 - np.sqrt(c / own) for c in parts] + [1.0 - np.sqrt(own / published)])
            lrv[t][0 if sc.payload.mass_kg <= 1.0 else 1].append(row[layout.ES_LRV_OUT]) if (
                sc.payload.mass_kg <= 1.0 or sc.payload.mass_kg >= 9.0) else None
    for t in at_s:
        table_t = np.array(shares[t])
        a = np.nanmedian(table_t, axis=0)
        widened = table_t[:, 2] > 0.0
        by = float(np.median(table_t[widened, 2])) if widened.any() else 0.0
        light, heavy = (float(np.median(x)) for x in lrv[t])
        print(f'| {name} | {t:g} s | {100 * a[0]:.0f} % (factor: 0-1 kg {light:.2f}, 9-10 kg {heavy:.2f}) | '
              f'{100 * a[1]:.0f} % | {100 * np.mean(widened):.0f} % of the runs, by {100 * by:.0f} % |', flush=True)


def fixed_payloads(seeds: int, seed0: int) -> None:
    """Published payload std over the RMS error at fixed 1 and 10 kg payloads (default disturbance), at 20 and
    60 s, with the start's residuals at the estimate of its end (the default) and with every one as it came."""
    print('| residuals of the start | payload | std / RMS error at 20 s | at 60 s |')
    print('|---|---|---|---|')
    for label, extra in (('at the estimate of its end (default)', {}),
                         ('as they came (`robust.noise_start_s` 0)', {'estimator.robust.noise_start_s': 0.0})):
        for kg in (1.0, 10.0):
            scenarios = [Scenario().with_overrides({'payload.mass_kg': kg, 'disturbance.seed': seed0 + i,
                                                          **extra}) for i in range(seeds)]
            batch = simulate_batch(scenarios)
            times = batch.estimates[0].time_s
            cells = []
            for t in bound.DEFAULT_AT_S:
                k = bound.nearest(times, t)
                err = [est.payload_kg[k] - truth_at(truth, times)[k]
                       for est, truth in zip(batch.estimates, batch.true_inertia)]
                std = np.median([est.mass_std_kg[k] for est in batch.estimates])
                cells.append(f'{std / np.sqrt(np.mean(np.square(err))):.2f}')
            print(f'| {label} | {kg:g} kg | {cells[0]} | {cells[1]} |', flush=True)


def main(argv: list[str] | None = None) -> int:
    """Sweep the drift threshold (and the check off), print the table and the fewest targets missed."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=study.SEEDS, help='runs per case (default %(default)s)')
    ap.add_argument('--seed0', type=int, default=study.SEED0, help='first seed (default %(default)s)')
    ap.add_argument('--thresholds', default='1.0,1.2,2,3,5,8',
                    help='robust.drift.threshold values (default %(default)s)')
    args = ap.parse_args(argv)
    study.SEED0 = args.seed0
    start = time.perf_counter()
    print(f'== interval targets against each other, {args.seeds} runs per case (seeds {args.seed0}-'
          f'{args.seed0 + args.seeds - 1}); targets: coverage {bound.COVERAGE[0]:g}-{bound.COVERAGE[1]:g} %, '
          f'half-width / (1.96 x oracle spread) <= {bound.EFFICIENCY:g} ==')
    spreads = oracle_spreads(args.seeds)
    settings = [(f'drift.threshold {k}', {'estimator.robust.drift.threshold': float(k)})
                for k in args.thresholds.split(',')]
    settings.append(('drift check off', {'estimator.robust.drift.memory_s': 0.0}))
    rows = []
    for label, setting in settings:
        rows.append((label, score(setting, args.seeds, spreads)))
        print(f'  scored {label}', file=sys.stderr, flush=True)
    fewest = table(rows)
    print(f'fewest interval targets missed by one setting: {fewest}')
    print()
    print('== where the default setting\'s c_m std comes from (median share of the published std) ==')
    print('| case | at | long-run variance factor | nominal prior\'s variance term | drift check\'s widening |')
    print('|---|---|---|---|---|')
    for name in (STEADY[0], bound.SLOW):
        decompose(name, args.seeds)
    print()
    print(f'== fixed payloads: the published std against the errors, {min(args.seeds, 40)} runs each ==')
    fixed_payloads(min(args.seeds, 40), args.seed0)
    print(f'({time.perf_counter() - start:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
