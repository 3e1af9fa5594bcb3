"""The drift check (robust_drift): a change too small for the alarm widens the interval, nothing else.

The kernel against its formula, the cases that leave the output as it is, and 1 kg changes: the 95 %
interval holds the truth far more often than without the check, while the estimate itself is bit for
bit the same.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation.model import robust_constants
from evarobot_lowlevel.estimation.robust import estimator as rb
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust.drift import RECENT_SHARE_MAX, recent_estimate
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.summary import truth_at

EQS = (rl.RC_EQ_V, rl.RC_EQ_W)


def _rc(overrides: dict | None = None) -> np.ndarray:
    sc = Scenario().with_overrides(overrides or {})
    return robust_constants(sc.estimator, sc.estimator_model())


def _row(rng: np.random.Generator, rc: np.ndarray, eq: int, shift: float) -> np.ndarray:
    """An equation-state row: 10 shares of data at theta, and recent data (1 share) at theta (1 + shift)."""
    es = np.zeros(rl.ES_SIZE)
    theta = rc[eq : eq + 3] * rng.uniform(0.8, 1.2, 3)
    for slots, share, th in (((rl.ES_SZP, rl.ES_SZY, rl.ES_SZZ, rl.ES_NW), 10.0, theta),
                             ((rl.ES_DSZP, rl.ES_DSZY, rl.ES_DSZZ, rl.ES_DNW), 1.0, theta * (1.0 + shift))):
        z = rng.normal(size=(300, 3)) * np.array([1.0, 0.3, 0.5])
        phi = z + 0.2 * rng.normal(size=(300, 3))
        y = phi @ th + 0.05 * rng.normal(size=300)
        es[slots[0] : slots[0] + 9] = share * (z.T @ phi).ravel()
        es[slots[1] : slots[1] + 3] = share * (z.T @ y)
        es[slots[2] : slots[2] + 9] = share * (z.T @ z).ravel()
        es[slots[3]] = share * 300
    es[rl.ES_THETA : rl.ES_THETA + 3] = theta
    es[rl.ES_SIGMA2], es[rl.ES_LRV] = 2.5e-3, 1.3
    es[rl.ES_SIGMA2_OUT], es[rl.ES_LRV_OUT] = 2.5e-3, 1.3  # published: the same (no start left in the sums)
    es[rl.ES_LAM : rl.ES_LAM + 3] = rc[eq + 3 : eq + 6]
    return es


def _widened(rows: np.ndarray, rc: np.ndarray, eq: int, use: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each row's covariance before and after `output_row` (the drift check), and the share pi."""
    cov = rb.covariance(rows, rc, eq)
    theta, out, pi = np.empty((len(rows), 3)), np.empty((len(rows), 9)), np.empty(len(rows))
    work = np.empty(rb.OUTPUT_WORK)
    for n, row in enumerate(rows):
        pi[n] = rb.output_row(use, row, rc, eq, theta[n], out[n], work)
        slot = rl.ES_CTHETA if use else rl.ES_THETA
        assert np.array_equal(theta[n], row[slot : slot + 3])  # the estimate is never moved
    return cov, out, pi


@pytest.mark.parametrize('eq', EQS)
def test_the_widening_is_its_formula(eq: int) -> None:
    """P_out = P + pi (P_recent + d d'), pi = max(0, 1 - k / z^2), z^2 = d_2^2 / P_recent,22; never below P."""
    rc = _rc()
    k = rc[rl.RC_DRIFT_K]
    rng = np.random.default_rng(3 + eq)
    top = 0.04 if eq == rl.RC_EQ_V else 0.008  # relative shifts of theta from nothing to clearly seen
    rows = np.array([_row(rng, rc, eq, shift) for shift in np.linspace(0.0, top, 24)])
    cov, out, pi = _widened(rows, rc, eq)
    ramp = 0
    for n in range(len(rows)):
        theta = rows[n, rl.ES_THETA : rl.ES_THETA + 3]
        recent, p_recent = np.empty(3), np.empty(9)
        wald = recent_estimate(rows[n], rc, eq, theta.copy(), cov[n].copy(), np.empty(200), recent, p_recent)
        d = recent - theta
        assert wald == pytest.approx(d @ np.linalg.solve(p_recent.reshape(3, 3), d), rel=1e-9)
        expected_pi = max(0.0, 1.0 - k / (d[2] ** 2 / p_recent[8]))  # the torque's gain alone
        assert pi[n] == pytest.approx(expected_pi, abs=1e-12)
        expected = cov[n] + expected_pi * (p_recent + np.outer(d, d).ravel())
        assert out[n] == pytest.approx(expected, rel=1e-9, abs=1e-300)
        # Every linear combination's variance (the published stds are such) is at least the estimate's own.
        assert np.linalg.eigvalsh((out[n] - cov[n]).reshape(3, 3)).min() >= -1e-12 * np.abs(cov[n]).max()
        ramp += 0.0 < expected_pi < 0.9
    assert np.mean(pi[-6:]) > np.mean(pi[:6]) + 0.3  # the larger the shift, the more the recent hypothesis counts
    assert ramp >= 3 and np.sum(pi == 0.0) >= 2


@pytest.mark.parametrize('case', ['candidate is the output', 'check off', 'recent data are most of it'])
def test_cases_that_keep_the_interval(case: str) -> None:
    rc = _rc({'estimator.robust.drift.memory_s': 0.0} if case == 'check off' else None)
    rows = np.array([_row(np.random.default_rng(9), rc, rl.RC_EQ_V, 0.3)])
    if case == 'recent data are most of it':
        rows[0, rl.ES_DNW] = 1.01 * RECENT_SHARE_MAX * rows[0, rl.ES_NW]
    if case == 'candidate is the output':
        rows[0, rl.ES_CCOV : rl.ES_CCOV + 9] = 0.5 * rb.covariance(rows, rc, rl.RC_EQ_V)[0]
    cov, out, pi = _widened(rows, rc, rl.RC_EQ_V, use=case == 'candidate is the output')
    if case == 'candidate is the output':  # the candidate's own covariance, as it is
        cov = rows[:, rl.ES_CCOV : rl.ES_CCOV + 9]
    assert pi[0] == 0.0 and np.array_equal(out, cov)
    if case == 'recent data are most of it':  # the same row with the usual weights is widened
        rows[0, rl.ES_DNW] = 0.1 * rows[0, rl.ES_NW]
        assert _widened(rows, rc, rl.RC_EQ_V)[2][0] > 0.0


def _small_changes(drift_s: float, seeds: range) -> tuple[float, list[np.ndarray]]:
    """Time-coverage from 10 s after a +-1 kg change (and 20 s on before it), and the payload rows.

    Without the drift alarm (test_robust_drift_alarm), which moves the estimate: here only the widening.
    """
    scenarios = [Scenario().with_overrides({'payload.mass_kg': 2.0 + (i % 5), 'sim.duration_s': 50.0,
                                            'payload.changes': f'{20 + 5 * (i % 4)}:{2.0 + (i % 5) + (-1) ** i}',
                                            'estimator.robust.drift.memory_s': drift_s, 'disturbance.seed': s,
                                            'estimator.robust.drift.alarm': 0.0})  # the widening alone
                 for i, s in enumerate(seeds)]
    batch = simulate_batch(scenarios)
    inside, total = 0, 0
    for sc, est, truth in zip(scenarios, batch.estimates, batch.true_inertia):
        change_at = float(sc.payload.changes.split(':')[0])
        t = est.time_s
        mask = (t >= change_at + 10.0) | ((t >= 20.0) & (t < change_at))
        err = np.abs(est.payload_kg - truth_at(truth, t))[mask]
        inside += int(np.sum(err <= 1.96 * est.mass_std_kg[mask]))
        total += int(mask.sum())
    return inside / total, [est.payload_kg for est in batch.estimates]


def test_a_small_change_widens_the_interval_until_it_holds_the_truth() -> None:
    seeds = range(7300, 7316)
    off, payload_off = _small_changes(0.0, seeds)
    on, payload_on = _small_changes(Scenario().estimator.drift_memory_s, seeds)  # the default
    assert off < 0.5  # what this is for: the interval missed the truth most of the time (26-31 % measured)
    assert on >= 0.75, (on, off)
    for a, b in zip(payload_off, payload_on):  # the estimate itself is the same
        assert np.array_equal(a, b)
