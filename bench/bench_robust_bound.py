"""The best any estimator could do on the study's cases (issue 8): an oracle scored as `bench_robust` scores ours.

The oracle knows everything but the payload mass: the motor force on the body (the currents), every other
parameter, the true body velocity, and for a change the change time. What it does not know is the
disturbance, the one noise of the plant. Over each hold of the disturbance (sample_time_s) the v-equation is

    M a_k = F_k + f_k,    f_k = (tau_r + tau_l) / r,  std sigma_f = sqrt(2) sigma / r      # eq. (24a)

with a_k the body's mean acceleration over hold k, F_k the known force, M = m_eff (payload + known rest).
Its least-squares mass from the holds since the start (or the change) up to T is off by

    e(T) = sum_k a_k f_k / sum_k a_k^2,   std(e(T)) = sigma_f / sqrt(sum_k a_k^2)   (the Cramer-Rao bound)

The regressors a_k are each run's true accelerations; f_k is drawn afresh (DRAWS times per run), so that
the fit is unbiased. Part of a run's acceleration is the disturbance's own doing (std sigma_f / M per hold,
0.04 m/s^2 by default, about 0.16 at 0.2 N m, against the eight's 0.14 rms): counted as information, it
flatters the oracle on rough floors, since an estimator cannot tell it from the force that caused it. So the
table also gives the best case on the reference's accelerations alone (the same run without disturbance),
closer to what instrumental variables can use. A run passes when |e| stays within the case's tolerance at every 0.1 s log sample the
study scores (from 20 s, or 30 s for the slow eight; from W s after a change to the end of the run).
Seeds, payloads and change times are the study's (`bench_robust`). Optimistic on purpose: the oracle knows
friction and the CoM, and the study's sensors are ideal only by default (exact speeds, effort from the current).

What it bounds: estimators that treat the held force as noise, white at its hold, and do not know its std.
An estimator that knew the std would also learn M from the size of the noise's effect (1/M); one that knew
the hold boundaries could difference each hold's force away (exact in a simulator, not on a floor). Both
are simulator artefacts. Cases whose hold is longer than the estimator's block (held 50 / 200 ms) are left
out: there 20 ms blocks see the force within a hold, which the oracle throws away (at 50 ms our estimator
met the target in more runs than this oracle did).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

sys.path.insert(0, str(__import__('pathlib').Path(__file__).resolve().parent))
from bench_robust import CHANGE_TIMES_S, CHANGES, SEED0, SEEDS, STEADY  # noqa: E402 (the study's cases)

DRAWS = 20  # fresh disturbance draws per run
LOG_S = 0.1  # the study's log period: the samples a run is scored on


def hold_accelerations(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, float]:
    """One run of `scenario`: the end time of each disturbance hold (s), the body's mean acceleration over it
    (m/s^2), and sigma_f (N), the std of the held force."""
    log = simulate(scenario)
    per_hold = max(1, round(scenario.disturbance.sample_time_s / log.period_s))
    v = log.true_state[::per_hold, 3]
    hold_s = per_hold * log.period_s
    end_s = np.arange(1, len(v)) * hold_s
    sigma_f = np.sqrt(2.0) * scenario.disturbance.effective_std_nm / scenario.robot.wheel_radius_m
    return end_s, np.diff(v) / hold_s, sigma_f


def best_case(end_s: np.ndarray, accel: np.ndarray, sigma_f: float, start_s: float, scored_from_s: float,
              tol_kg: float, draws: int, rng: np.random.Generator) -> tuple[float, float]:
    """The oracle's mass std at `scored_from_s` (kg) and its share of `draws` within `tol_kg` at every log
    sample from `scored_from_s` on, fitting the holds that end after `start_s`."""
    keep = end_s > start_s + 1e-9
    t, a = end_s[keep], accel[keep]
    info = np.cumsum(a * a)
    scored = np.arange(np.ceil(scored_from_s / LOG_S - 1e-9), np.floor(t[-1] / LOG_S + 1e-9) + 1) * LOG_S
    at = np.searchsorted(t, scored + 1e-9) - 1  # the last hold ended by each scored sample
    at = at[at >= 0]
    std_kg = sigma_f / np.sqrt(info[at[0]])
    passed = 0
    for _ in range(draws):
        err = np.cumsum(a * rng.standard_normal(len(a)) * sigma_f) / info
        passed += bool(np.abs(err[at]).max() <= tol_kg)
    return std_kg, passed / draws


def case_row(scenarios: list[Scenario], start_s: list[float], scored_s: list[float], tol_kg: float,
             rng: np.random.Generator) -> str:
    """Table cells of one case: share and std (median / worst) of the best case, with the run's accelerations
    and with the reference's alone (the same run without disturbance)."""
    cells = []
    for quiet in (False, True):
        shares, stds = [], []
        for sc, t0, t1 in zip(scenarios, start_s, scored_s):
            end_s, accel, sigma_f = hold_accelerations(sc)
            if quiet:  # the same run without disturbance; the noise stays the case's
                end_s, accel, _ = hold_accelerations(sc.with_overrides({'disturbance.std_nm': 0.0,
                                                                        'disturbance.noise_power_nm2_s': 0.0}))
            std, share = best_case(end_s, accel, sigma_f, t0, t1, tol_kg, DRAWS, rng)
            shares.append(share)
            stds.append(std)
        cells.append(f'{100 * np.mean(shares):.1f} % ({np.median(stds):.2f} / {np.max(stds):.2f} kg)')
    return ' | '.join(cells)


def main() -> int:
    """Print the table: each case of the study, its target, and the best case's share and std where scoring starts."""
    start = time.perf_counter()
    rng = np.random.default_rng(SEED0)
    print(f'== best case: the payload mass knowing all else, {SEEDS} runs x {DRAWS} draws per case '
          f'(seeds {SEED0}-{SEED0 + SEEDS - 1}) ==')
    print('| case | target | best case meets it in (its std where scoring starts: median / worst) | '
          'the same on the reference\'s accelerations alone |')
    print('|---|---|---|---|')
    block_s = Scenario().estimator.block_s
    for name, (overrides, from_s, tol) in STEADY.items():
        if Scenario().with_overrides(overrides).disturbance.sample_time_s > block_s:
            print(f'| {name} | (left out: the hold is longer than the {1000 * block_s:g} ms block) | | |')
            continue
        scenarios = [Scenario().with_overrides({**overrides, 'payload.mass_kg': 10.0 * (i % 11) / 10,
                                                'disturbance.seed': SEED0 + i}) for i in range(SEEDS)]
        cells = case_row(scenarios, [0.0] * SEEDS, [from_s] * SEEDS, tol, rng)
        print(f'| {name} | ±{tol:g} kg from {from_s:g} s | {cells} |', flush=True)
    for name, (step, within_s) in CHANGES.items():
        lo, hi = (0.0, 10.0 - step) if step > 0 else (-step, 10.0)
        at = [CHANGE_TIMES_S[i % len(CHANGE_TIMES_S)] for i in range(SEEDS)]
        scenarios = []
        for i in range(SEEDS):
            payload = lo + (hi - lo) * (i % 11) / 10
            scenarios.append(Scenario().with_overrides({'payload.mass_kg': payload, 'disturbance.seed': SEED0 + i,
                                                        'payload.changes': f'{at[i]}:{payload + step}'}))
        cells = case_row(scenarios, at, [a + within_s for a in at], 0.5, rng)
        print(f'| {name} (change time known) | ±0.5 kg from {within_s:g} s after | {cells} |', flush=True)
    print(f'({time.perf_counter() - start:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
