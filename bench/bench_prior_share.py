"""The nominal prior's share of the payload interval, at the pull the data show or at the prior's spread.

The estimate carries the nominal robot's prior (weight Lambda), and so its bias A^-1 Lambda (theta0 - theta_true).
The published interval states that bias at the pull the data show, min(Sigma_0, (theta0 - theta_u)^2 + V)
per parameter (`estimation/robust/sums.py` `pulled_prior_var`); the tests take the prior's full spread
Sigma_0 (wide enough for 50 kg at 0.3 m). This bench scores both on plants that are not the model (friction
off, a Coulomb term the model lacks, the payload's CoM elsewhere) and on payloads beyond the study's:
per row, 100 runs (payloads cycling over the row's range, seeds from --seed0), the share of the settled
samples whose 95 % interval holds the truth, and the median std over the RMS error at the row's first
efficiency time. The Sigma_0 column is the published interval with the c_m share put back at Sigma_0
(the drift check's widening left as it is).

    python bench/bench_prior_share.py [--seeds 100] [--seed0 5000]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from evarobot_lowlevel.estimation.model import robust_constants
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import sums as rs
from evarobot_lowlevel.estimation.robust.estimator import output
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper
from evarobot_lowlevel.sim.summary import truth_at

SLOW = {'trajectory.period_s': 120.0, 'sim.duration_s': 120.0}
# label: overrides, payload range (kg), settled from (s), read at (s)
ROWS = {
    'default eight, nominal plant': ({}, (0.0, 10.0), 20.0, 20.0),
    '120 s eight, nominal plant': (SLOW, (0.0, 10.0), 30.0, 30.0),
    '120 s eight, payloads 10-20 kg': (SLOW, (10.0, 20.0), 30.0, 30.0),
    '120 s eight, viscous friction x3': ({**SLOW, 'plant.motor.viscous_friction_nm_s_per_rad': 3e-4}, (0.0, 10.0),
                                         30.0, 30.0),
    '120 s eight, viscous friction x0.3': ({**SLOW, 'plant.motor.viscous_friction_nm_s_per_rad': 0.3e-4},
                                           (0.0, 10.0), 30.0, 30.0),
    '120 s eight, Coulomb 2 mN m': ({**SLOW, 'plant.motor.coulomb_friction_nm': 0.002}, (0.0, 10.0), 30.0, 30.0),
    '120 s eight, payload CoM +0.1 m': ({**SLOW, 'payload.com_x_m': 0.1}, (0.0, 10.0), 30.0, 30.0),
}


def sigma0_ratio(rows: np.ndarray, rc: np.ndarray, cov_pub: np.ndarray) -> np.ndarray:
    """Per v-equation state row: the published c_m std with its prior share at Sigma_0, over the published std."""
    eq = rl.RC_EQ_V
    sigma0 = np.ascontiguousarray(rc[eq + rl.EQ_PRIOR_VAR : eq + rl.EQ_PRIOR_VAR + 3])
    theta0 = np.ascontiguousarray(rc[eq + rl.EQ_THETA0 : eq + rl.EQ_THETA0 + 3])
    out = np.ones(len(rows))
    pull, a, ainv = np.empty(3), np.empty(9), np.empty(9)
    for n, row in enumerate(rows):
        if row[rl.ES_GMM] > 0.0 or not cov_pub[n, 8] > 0.0:
            continue  # after a change that carried information the prior is inside the GMM normal matrix
        row = np.ascontiguousarray(row)
        rs.pulled_prior_var(row, row[rl.ES_SZZ_EFF : rl.ES_SZZ_EFF + 9], sigma0, theta0, row[rl.ES_SIGMA2_OUT], a,
                            ainv, pull)
        lam = row[rl.ES_LAM : rl.ES_LAM + 3]
        inv = np.linalg.inv(row[rl.ES_SZP : rl.ES_SZP + 9].reshape(3, 3) + np.diag(lam))
        extra = float(np.sum(inv[2] ** 2 * lam**2 * (sigma0 - pull)))  # [A^-1 Lambda (S0 - v) Lambda A^-T]_cm,cm
        out[n] = np.sqrt((cov_pub[n, 8] + extra) / cov_pub[n, 8])
    return out


def score_row(overrides: dict, payloads: tuple[float, float], from_s: float, at_s: float, seeds: int,
              seed0: int) -> tuple[float, float, float, float]:
    """Coverage (published, Sigma_0) of the settled samples and median std / RMS error at at_s (both)."""
    inside: dict[bool, list] = {True: [], False: []}
    errs, stds = [], ([], [])
    lo, hi = payloads
    for i in range(seeds):
        sc = Scenario().with_overrides({**overrides, 'payload.mass_kg': lo + (hi - lo) * (i % 11) / 10,
                                        'disturbance.seed': seed0 + i})
        run = Stepper(sc, log_steps=False)
        run.advance(run.steps + 1)
        log = run.log()
        est, rc = log.estimates, robust_constants(sc.estimator, sc.estimator_model())
        rows = run.est_log[:, rl.BS_SIZE : rl.BS_SIZE + rl.ES_SNAP]
        ratio = sigma0_ratio(rows, rc, output(run.est_log, rc)[2])
        t = est.time_s
        err = est.payload_kg - truth_at(log.true_inertia, t)
        settled = t >= from_s
        inside[True].append(np.abs(err[settled]) <= 1.96 * est.mass_std_kg[settled])
        inside[False].append(np.abs(err[settled]) <= 1.96 * (est.mass_std_kg * ratio)[settled])
        k = int(np.argmin(np.abs(t - at_s)))
        errs.append(err[k])
        stds[0].append(est.mass_std_kg[k])
        stds[1].append(est.mass_std_kg[k] * ratio[k])
    rms = float(np.sqrt(np.mean(np.square(errs))))
    cov = [100.0 * float(np.mean(np.concatenate(inside[p]))) for p in (True, False)]
    return cov[0], cov[1], float(np.median(stds[0])) / rms, float(np.median(stds[1])) / rms


def main(argv: list[str] | None = None) -> int:
    """Print the table of the prior's share, pulled and at Sigma_0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=100, help='runs per row (default %(default)s)')
    ap.add_argument('--seed0', type=int, default=5000, help='first seed (default %(default)s)')
    args = ap.parse_args(argv)
    start = time.perf_counter()
    print(f'== the nominal prior\'s share of the payload interval, {args.seeds} runs per row (seeds {args.seed0}-'
          f'{args.seed0 + args.seeds - 1}) ==')
    print('| plant and case | payloads | interval holds the truth: pulled (published) / at Sigma_0 | '
          'median std / RMS error at the first efficiency time: pulled / Sigma_0 |')
    print('|---|---|---|---|')
    for label, (overrides, payloads, from_s, at_s) in ROWS.items():
        c_pub, c_s0, r_pub, r_s0 = score_row(overrides, payloads, from_s, at_s, args.seeds, args.seed0)
        print(f'| {label} | {payloads[0]:g}-{payloads[1]:g} kg | {c_pub:.1f} / {c_s0:.1f} % from {from_s:g} s | '
              f'{r_pub:.2f} / {r_s0:.2f} at {at_s:g} s |', flush=True)
        print(f'  scored {label} ({time.perf_counter() - start:.0f} s)', file=sys.stderr, flush=True)
    print(f'({time.perf_counter() - start:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
