"""The best an estimator of ours could do on the study's cases, and the targets set from it (issue 30).

The oracle knows everything but the payload mass: the motor force on the body (the currents), friction,
the CoM, the true body velocity, and for a change its time. What it does not know is the disturbance, the
one noise of the plant. Over each hold k of the disturbance (sample_time_s) the v-equation is

    M a_k = F_k + f_k,    f_k = (tau_r + tau_l) / r,  std sigma_f = sqrt(2) sigma / r      # eq. (24a)

with a_k the body's mean acceleration over the hold (true), F_k the known force, f_k the held disturbance
force (true: the run's own, regenerated from its seed), M = m_eff (payload + known rest). The measured
a_k are no regressors: they hold the same hold's f_k (they correlate 0.42 with it at 0.1 N m),
so least squares on them is biased and claims about 1.34x the information there is. The oracle uses the
reference's acceleration z_k (the trajectory's, noise-free) as instrument, as our estimator does:

    M_hat = sum z_k F_k / sum z_k a_k,   e(T) = M_hat - M = -sum z_k f_k / sum z_k a_k,
    stated spread  s(T) = sigma_f sqrt(sum z_k^2) / |sum z_k a_k|,

over the holds from the start (or the change) that have ended by T. It is scored as `bench_robust` scores
the estimator: the same seeds, payloads and change times, every 0.1 s log sample from where the case's
scoring starts to the end of the study's 60 s run (the 120 s eight runs for 120 s; up to 60 s it is
the study's run sample for sample).

Assumptions: the held forces are independent from hold to hold and of the reference (so z is a valid
instrument and the spread's formula holds to first order in 1/holds); the equation is exact over a hold
(the oracle's F_k is the true force); nothing but the payload changes at a change.

With the excitation on (`--set trajectory.excitation=auto`) z is the commanded speed's acceleration, the
excitation in it, as the estimator's instruments have it. `auto`'s gate follows the estimate, so z then
depends on earlier holds' forces, never on the current one's: it stays a valid instrument (sum z_k f_k a
martingale), and the spread's formula holds to the same order.

What it bounds: estimators that take the disturbance as white noise at the scale of their blocks and use
the reference as instrument. It is no Cramer-Rao bound of the simulator: inside a held slot the
disturbance is constant, so differencing the 1 ms steps of one 10 ms hold cancels it exactly, and one
that knew sigma would also learn M from how strongly the noise moves the body (1/M). Both are artefacts
of a simulator, not of a floor. Where the hold is longer than the estimator's 20 ms block (held 50 /
200 ms) the estimator's blocks see the force within a hold: there the oracle is printed but bounds nothing.

The targets (issue 30, item 2), measured on the estimator in batch mode, 100 runs per case:
- calibration: the 95 % interval holds the truth in 93-98 % of settled samples (pooled), every case;
- efficiency: the RMS payload error over runs at most 1.1x the oracle's spread (RMS over runs of s(T)) at
  20 s and 60 s (30 s and 120 s on the 120 s eight, run for 120 s), and the median 95 % half-width at most
  1.1 x 1.96 x that spread; cases where the oracle bounds something;
- a 3 kg change at the default disturbance within +-0.5 kg from 5 s after it in at least 88 of 100 runs.
Last, per case, the share of the settled samples the oracle's own 95 % interval holds the truth in.

    python bench/bench_robust_bound.py [--seeds 100] [--seed0 5000] [--set trajectory.excitation=auto]
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from evarobot_lowlevel.model.disturbance import DisturbanceSource
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import truth_at
from evarobot_lowlevel.trajectory import velocities
from evarobot_lowlevel.trajectory.scaling import scaled_trajectory

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_robust as study  # noqa: E402 (the study's cases, seeds and settled samples)

STUDY_END_S = 60.0  # the study's runs are this long: the side-by-side table scores up to here
SLOW = 'eight, 120 s period'  # its efficiency is read at 30 s and 120 s, so it runs for 120 s
EFFICIENCY_AT_S = {SLOW: (30.0, 120.0)}
DEFAULT_AT_S = (20.0, 60.0)
COVERAGE = (93.0, 98.0)  # % of settled samples inside the 95 % interval
EFFICIENCY = 1.1  # RMS error and half-width at most this times the oracle's spread
CHANGE_RUNS = 88  # of 100: a 3 kg change within +-0.5 kg from 5 s after it


@dataclasses.dataclass
class Holds:
    """One run hold by hold: end time (s), reference and true body acceleration (m/s^2), held force (N)."""

    end_s: np.ndarray
    z: np.ndarray
    a: np.ndarray
    f: np.ndarray
    sigma_f: float


def holds(scenario: Scenario) -> Holds:
    """The oracle's data of one run of `scenario`: simulated for the true accelerations, the held force
    regenerated from the disturbance's seed, the reference's acceleration from the trajectory (with the
    excitation on, from the commanded speed, which holds it)."""
    log = simulate(scenario)
    hold_s = scenario.disturbance.sample_time_s
    per_hold = max(1, round(hold_s / log.period_s))
    hold_s = per_hold * log.period_s
    count = (len(log.time_s) - 1) // per_hold
    edges_s = np.arange(count + 1) * hold_s
    a = np.diff(log.true_state[::per_hold, 3][:count + 1]) / hold_s
    if scenario.trajectory.excitation == 'off':
        z = np.diff(velocities(edges_s, scaled_trajectory(scenario)[0].tc)[:, 0]) / hold_s
    else:  # the commanded speed, the excitation in it: the reference the estimator's instruments see
        z = np.diff(log.cmd_vel[::per_hold, 0][:count + 1]) / hold_s
    tau = DisturbanceSource(scenario.disturbance).for_duration(scenario.sim.duration_s)[:count]
    r = scenario.robot.wheel_radius_m
    sigma_f = np.sqrt(2.0) * scenario.disturbance.effective_std_nm / r
    return Holds(edges_s[1:], z, a, (tau[:, 0] + tau[:, 1]) / r, float(sigma_f))


def oracle(h: Holds, start_s: float, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The oracle's payload error (kg) and stated spread (kg) at each of `times_s`, from the holds that
    start at or after `start_s` and have ended by then (NaN before the first)."""
    keep = h.end_s > start_s + 1e-9
    t, z = h.end_s[keep], h.z[keep]
    zf, za, zz = np.cumsum(z * h.f[keep]), np.cumsum(z * h.a[keep]), np.cumsum(z * z)
    at = np.searchsorted(t, np.asarray(times_s) + 1e-9) - 1  # the last hold ended by each time
    err, spread = np.full(len(at), np.nan), np.full(len(at), np.nan)
    ok = at >= 0
    err[ok] = -zf[at[ok]] / za[at[ok]]
    spread[ok] = h.sigma_f * np.sqrt(zz[at[ok]]) / np.abs(za[at[ok]])
    return err, spread


def within(err: np.ndarray, times_s: np.ndarray, from_s: float, tol_kg: float, until_s: float = np.inf) -> bool:
    """The study's test of a run: |err| <= tol_kg at every log sample from `from_s` to `until_s`."""
    scored = (times_s >= from_s) & (times_s <= until_s + 1e-9)
    return bool(np.all(np.abs(err[scored]) <= tol_kg))


@dataclasses.dataclass
class Case:
    """One case's runs: estimator errors and 95 % half-widths, the oracle's errors and spreads, all at the
    log times (s); the settled mask; the study's path test (from, tolerance); the efficiency times."""

    name: str
    times_s: np.ndarray
    est_err: np.ndarray  # (runs, samples)
    est_half: np.ndarray
    orc_err: np.ndarray
    orc_spread: np.ndarray
    settled: np.ndarray  # (runs, samples) bool
    from_s: np.ndarray  # (runs,)
    tol_kg: float
    at_s: tuple[float, ...] = ()
    bounded: bool = True


def run_case(name: str, scenarios: list[Scenario], start_s: list[float], from_s: list[float], tol_kg: float,
             change_at_s: list[float] | None = None, at_s: tuple[float, ...] = (), bounded: bool = True) -> Case:
    """Run `scenarios` in batch mode (the estimator) and one by one (the oracle's true accelerations);
    settled samples from `from_s`, or as the study's change rows have them around `change_at_s`, up to the
    study's run length."""
    batch = simulate_batch(scenarios)
    times = batch.estimates[0].time_s
    est_err, est_half, orc_err, orc_spread, masks = [], [], [], [], []
    for i, (sc, est, truth) in enumerate(zip(scenarios, batch.estimates, batch.true_inertia)):
        est_err.append(est.payload_kg - truth_at(truth, times))
        est_half.append(1.96 * est.mass_std_kg)
        err, spread = oracle(holds(sc), start_s[i], times)
        orc_err.append(err)
        orc_spread.append(spread)
        settled = times >= from_s[i] if change_at_s is None else study.change_settled(times, change_at_s[i])
        masks.append(settled & (times <= STUDY_END_S + 1e-9))
    return Case(name, times, np.array(est_err), np.array(est_half), np.array(orc_err), np.array(orc_spread),
                np.array(masks), np.array(from_s), tol_kg, at_s, bounded)


def cases(seeds: int) -> list[Case]:
    """Every case of the study with `seeds` runs each (the 120 s eight run for 120 s)."""
    block_s = Scenario().estimator.block_s
    out = []
    for name, (overrides, from_s, tol) in study.STEADY.items():
        if name == SLOW:
            overrides = {**overrides, 'sim.duration_s': 120.0}
        scenarios = study.steady_scenarios(overrides, seeds)
        bounded = scenarios[0].disturbance.sample_time_s <= block_s
        out.append(run_case(name, scenarios, [0.0] * seeds, [from_s] * seeds, tol,
                            at_s=EFFICIENCY_AT_S.get(name, DEFAULT_AT_S), bounded=bounded))
        print(f'  ran {name}', file=sys.stderr, flush=True)
    for name, (step, within_s) in study.CHANGES.items():
        scenarios, at = study.change_scenarios(step, seeds)
        out.append(run_case(name, scenarios, at, [t + within_s for t in at], 0.5, at))
        print(f'  ran {name}', file=sys.stderr, flush=True)
    return out


def passes(case: Case, err: np.ndarray) -> int:
    """Runs of `case` that pass the study's path test with errors `err`, up to the study's run length."""
    return sum(within(e, case.times_s, f, case.tol_kg, STUDY_END_S) for e, f in zip(err, case.from_s))


def nearest(times_s: np.ndarray, t_s: float) -> int:
    """Index of the log sample nearest `t_s`."""
    return int(np.argmin(np.abs(times_s - t_s)))


def sample(case: Case, t_s: float) -> int:
    """Index of the log sample of `case` at `t_s`."""
    return nearest(case.times_s, t_s)


def pooled_coverage(err: np.ndarray, half: np.ndarray, settled: np.ndarray) -> float:
    """% of the settled samples (runs, samples) whose 95 % half-width `half` holds the error `err`, pooled."""
    return float(100.0 * np.sum((np.abs(err) <= half) & settled) / np.sum(settled))


def spread_at(case: Case, t_s: float) -> float:
    """The oracle's spread at `t_s`: RMS over runs of its stated spread (kg)."""
    return float(np.sqrt(np.mean(case.orc_spread[:, sample(case, t_s)] ** 2)))


def side_by_side(all_cases: list[Case]) -> None:
    """The study's path test: its target, and the runs of the oracle and of the estimator that pass it, with
    each one's RMS error over runs where scoring starts (the oracle's beside the spread it states)."""
    runs = len(all_cases[0].est_err)
    print('| case | target | oracle: runs; where scoring starts, stated spread / RMS error | '
          'estimator: runs; RMS error there |')
    print('|---|---|---|---|')
    for c in all_cases:
        first = [sample(c, f) for f in c.from_s]
        rms = lambda err: float(np.sqrt(np.mean([e[k] ** 2 for e, k in zip(err, first)])))  # noqa: E731
        stated = float(np.sqrt(np.mean([s[k] ** 2 for s, k in zip(c.orc_spread, first)])))
        if c.name in study.STEADY:
            target = f'±{c.tol_kg:g} kg from {study.STEADY[c.name][1]:g} s'
        else:
            target = f'±0.5 kg from {study.CHANGES[c.name][1]:g} s after'
        mark = '' if c.bounded else ' (hold > block: bounds nothing)'
        print(f'| {c.name} | {target} | {passes(c, c.orc_err)}/{runs}{mark}; {stated:.2f} / {rms(c.orc_err):.2f} kg '
              f'| {passes(c, c.est_err)}/{runs}; {rms(c.est_err):.2f} kg |', flush=True)


def verdict(ok: bool, bounded: bool = True) -> str:
    """A target's cell: met, MISSED, or (where the oracle bounds nothing) no target."""
    return ('met' if ok else 'MISSED') if bounded else 'no target'


def targets(all_cases: list[Case]) -> int:
    """Print each target met / missed with its figures; the number missed."""
    runs = len(all_cases[0].est_err)
    missed = 0
    print('| case | 95 % interval holds the truth (93-98 % of settled samples) | at | RMS error / oracle spread '
          '(<= 1.1) | median 95 % half-width / (1.96 x spread) (<= 1.1) |')
    print('|---|---|---|---|---|')
    for c in all_cases:
        inside = pooled_coverage(c.est_err, c.est_half, c.settled)
        ok = COVERAGE[0] <= inside <= COVERAGE[1]
        missed += not ok
        cover = f'{inside:.2f} % {verdict(ok)}'
        for t in c.at_s or (None,):
            if t is None:
                print(f'| {c.name} | {cover} | | | |')
                continue
            k, s = sample(c, t), spread_at(c, t)
            rms = float(np.sqrt(np.mean(c.est_err[:, k] ** 2)))
            half = float(np.median(c.est_half[:, k]))
            rms_ok, half_ok = rms <= EFFICIENCY * s, half <= EFFICIENCY * 1.96 * s
            missed += c.bounded * ((not rms_ok) + (not half_ok))
            print(f'| {c.name} | {cover} | {t:g} s | {rms:.3f} / {s:.3f} kg = {rms / s:.2f} '
                  f'{verdict(rms_ok, c.bounded)} | {half:.3f} / {1.96 * s:.3f} kg = {half / (1.96 * s):.2f} '
                  f'{verdict(half_ok, c.bounded)} |')
            cover = '〃'
    print()
    for c in all_cases:
        if c.name in ('+3 kg', '-3 kg'):
            n = passes(c, c.est_err)
            ok = n >= CHANGE_RUNS * runs / 100
            missed += not ok
            print(f'{c.name} change at the default disturbance, within ±0.5 kg from 5 s after it: {n}/{runs} runs '
                  f'(target >= {CHANGE_RUNS}/100; the oracle {passes(c, c.orc_err)}/{runs}) {verdict(ok)}')
    return missed


def coverages(all_cases: list[Case]) -> None:
    """Per case, the share of the settled samples that the oracle's 95 % interval (1.96 x its stated spread)
    holds the truth in, beside the estimator's on the same samples: where the data put the calibration
    target. The samples are those the oracle speaks at: all settled ones, after the change on change rows."""
    print('| case | samples | the oracle\'s 95 % interval holds the truth | the estimator\'s |')
    print('|---|---|---|---|')
    for c in all_cases:
        scored = c.settled & np.isfinite(c.orc_err)
        orc = pooled_coverage(c.orc_err, 1.96 * c.orc_spread, scored)
        mark = '' if c.bounded else ' (hold > block: bounds nothing)'
        which = 'settled' if c.name in study.STEADY else 'settled, after the change'
        print(f'| {c.name} | {which} | {orc:.2f} %{mark} | {pooled_coverage(c.est_err, c.est_half, scored):.2f} % |')


def main(argv: list[str] | None = None) -> int:
    """Run the study's cases, print the oracle beside the estimator, then the targets."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=study.SEEDS, help='runs per case (default %(default)s)')
    ap.add_argument('--seed0', type=int, default=study.SEED0, help='first seed (default %(default)s)')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='scenario override for every run, e.g. trajectory.excitation=auto (repeatable)')
    args = ap.parse_args(argv)
    study.SEED0 = args.seed0
    study.set_extra(args.set)
    start = time.perf_counter()
    print(f'== the oracle beside the estimator, {args.seeds} runs per case (seeds {study.SEED0}-'
          f'{study.SEED0 + args.seeds - 1}), scored as bench_robust scores the estimator ==')
    all_cases = cases(args.seeds)
    side_by_side(all_cases)
    print()
    print(f'== targets from the bound, {args.seeds} runs per case ==')
    missed = targets(all_cases)
    print(f'{missed} target(s) missed ({time.perf_counter() - start:.0f} s)')
    print()
    print(f'== calibration: the oracle\'s interval beside the estimator\'s, {args.seeds} runs per case ==')
    coverages(all_cases)
    return 0


if __name__ == '__main__':
    sys.exit(main())
