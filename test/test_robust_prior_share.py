"""The nominal prior's share of the published interval: the pull the data show, at most the prior's spread.

`sums.pulled_prior_var` against numpy: the data's own estimate theta_u = S_zphi^-1 S_zy, its variance
V = s2 S_zphi^-1 S_zz S_zphi^-T, and min(Sigma_0, (theta0 - theta_u)^2 + V_pp) per parameter; Sigma_0 where
S_zphi is singular. The published covariance of a run's state row is the sandwich with that variance, the
tests' one (published=False) the sandwich with Sigma_0.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation.model import robust_constants
from evarobot_lowlevel.estimation.robust import estimator as rb
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import sums as rs
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper

pytestmark = pytest.mark.timeout(300)
SIGMA0 = np.array([0.8, 0.09, 0.34])  # the default v-equation's prior variance, about
THETA0 = np.array([-0.38, 0.0, 0.83])


def _row(n: int, seed: int, theta: np.ndarray) -> np.ndarray:
    """An equation-state row with the IV sums of n blocks of y = p theta + noise (instrument z = p + noise)."""
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3)) * (0.5, 0.05, 0.3)
    z = p + 0.1 * rng.standard_normal((n, 3)) * (0.5, 0.05, 0.3)
    y = p @ theta + 0.02 * rng.standard_normal(n)
    row = np.zeros(rl.ES_SIZE)
    row[rl.ES_SZP : rl.ES_SZP + 9] = (z.T @ p).ravel()
    row[rl.ES_SZY : rl.ES_SZY + 3] = z.T @ y
    row[rl.ES_SZZ : rl.ES_SZZ + 9] = (z.T @ z).ravel()
    return row


def _numpy_pull(row: np.ndarray, scale: float) -> np.ndarray:
    szp = row[rl.ES_SZP : rl.ES_SZP + 9].reshape(3, 3)
    inv = np.linalg.inv(szp)
    theta_u = inv @ row[rl.ES_SZY : rl.ES_SZY + 3]
    v = scale * inv @ row[rl.ES_SZZ : rl.ES_SZZ + 9].reshape(3, 3) @ inv.T
    return np.minimum(SIGMA0, (THETA0 - theta_u) ** 2 + np.diag(v))


@pytest.mark.parametrize('n', [5, 50, 5000])
def test_the_pull_is_the_data_estimates_distance_and_spread(n: int) -> None:
    theta = np.array([-0.6, 0.02, 0.6])  # c_m about 0.23 off the prior's: a payload
    row, out = _row(n, 3 + n, theta), np.empty(3)
    scale = 0.02**2
    rs.pulled_prior_var(row, row[rl.ES_SZZ : rl.ES_SZZ + 9], SIGMA0, THETA0, scale, np.empty(9), np.empty(9), out)
    np.testing.assert_allclose(out, _numpy_pull(row, scale), rtol=1e-9)
    if n == 5000:  # plenty of data: c_m's share is its distance, far under the prior's spread
        assert out[2] == pytest.approx((THETA0[2] - theta[2]) ** 2, rel=0.05)
        assert out[2] < 0.2 * SIGMA0[2]


def test_without_data_the_pull_is_the_prior_spread() -> None:
    out = np.empty(3)
    rs.pulled_prior_var(np.zeros(rl.ES_SIZE), np.zeros(9), SIGMA0, THETA0, 1.0, np.empty(9), np.empty(9), out)
    np.testing.assert_array_equal(out, SIGMA0)
    row = _row(2, 11, THETA0)  # two blocks for three parameters: singular
    row[rl.ES_SZP : rl.ES_SZP + 9] = 0.0
    rs.pulled_prior_var(row, row[rl.ES_SZZ : rl.ES_SZZ + 9], SIGMA0, THETA0, 1.0, np.empty(9), np.empty(9), out)
    np.testing.assert_array_equal(out, SIGMA0)
    row = _row(5000, 12, THETA0)  # data enough, but no noise level yet (sigma^2 is 0 until 2 degrees of freedom)
    rs.pulled_prior_var(row, row[rl.ES_SZZ : rl.ES_SZZ + 9], SIGMA0, THETA0, 0.0, np.empty(9), np.empty(9), out)
    np.testing.assert_array_equal(out, SIGMA0)


def _sandwich(row: np.ndarray, var: np.ndarray, scale: float, szz: np.ndarray) -> np.ndarray:
    lam = np.diag(row[rl.ES_LAM : rl.ES_LAM + 3])
    ainv = np.linalg.inv(row[rl.ES_SZP : rl.ES_SZP + 9].reshape(3, 3) + lam)
    data = scale * ainv @ szz.reshape(3, 3) @ ainv.T
    return data + ainv @ lam @ np.diag(var) @ lam @ ainv.T


def test_the_published_interval_takes_the_pull_and_the_tests_the_prior() -> None:
    sc = Scenario().with_overrides({'trajectory.period_s': 120.0, 'sim.duration_s': 30.0, 'payload.mass_kg': 8.0,
                                    'disturbance.seed': 4242})
    run = Stepper(sc, log_steps=False)
    run.advance(run.steps + 1)
    rc = robust_constants(sc.estimator, sc.estimator_model())
    row = run.est_log[-1, rl.BS_SIZE : rl.BS_SIZE + rl.ES_SNAP].copy()
    assert row[rl.ES_GMM] == 0.0
    eq = rl.RC_EQ_V
    sigma0 = rc[eq + rl.EQ_PRIOR_VAR : eq + rl.EQ_PRIOR_VAR + 3]
    theta0 = rc[eq + rl.EQ_THETA0 : eq + rl.EQ_THETA0 + 3]
    s_eff = row[rl.ES_SZZ_EFF : rl.ES_SZZ_EFF + 9]  # the score's S_zz with the instruments' lags (`hac`)
    pull = np.empty(3)
    rs.pulled_prior_var(row, s_eff, sigma0, theta0, row[rl.ES_SIGMA2_OUT], np.empty(9), np.empty(9), pull)
    assert pull[2] < 0.5 * sigma0[2]  # 8 kg on the slow eight: the data place c_m well inside the prior's spread
    published = _sandwich(row, pull, row[rl.ES_SIGMA2_OUT], s_eff).ravel()
    np.testing.assert_allclose(rb.covariance(row, rc, eq)[0], published, rtol=1e-9)
    tests = row[rl.ES_SIGMA2] * row[rl.ES_LRV]
    np.testing.assert_allclose(rb.covariance(row, rc, eq, published=False)[0],
                               _sandwich(row, sigma0, tests, row[rl.ES_SZZ : rl.ES_SZZ + 9]).ravel(), rtol=1e-9)
    assert rb.covariance(row, rc, eq)[0, 8] < rb.covariance(row, rc, eq, published=False)[0, 8]
