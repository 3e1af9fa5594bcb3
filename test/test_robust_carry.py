"""Payload changes that carry the payload-independent friction ratios (GMM form, estimation/robust_gmm.py).

The kernels against numpy, the carried information's meaning, no wild value for changes early and
late in a run, and faster following of 3 and 6 kg changes than without the carry.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import change as robust_change
from evarobot_lowlevel.estimation.robust.gmm import CARRY_RATIO_REL, carried_information
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.summary import truth_at


def test_carried_information_constrains_only_the_friction_ratio() -> None:
    theta = np.array([-0.2, 0.01, 0.44])
    cov2 = np.array([[4e-6, 0.0, 1e-6], [0.0, 1e-4, 0.0], [1e-6, 0.0, 9e-6]])
    cov = cov2.ravel()
    omega, omth = np.empty(9), np.empty(3)
    carried_information(theta, cov, 0.6, 0.0, omega, omth)
    om = omega.reshape(3, 3)
    k = theta[0] / theta[2]
    # any theta with the old ratio (a new payload: c_v and c_m scale together) gets no information
    assert om @ np.array([k, 0.0, 1.0]) == pytest.approx(np.zeros(3), abs=1e-9)
    grad = np.array([1 / theta[2], 0.0, -theta[0] / theta[2] ** 2])
    var_q = 0.6**2 * (grad @ cov2 @ grad + (CARRY_RATIO_REL * k) ** 2)
    q = np.array([1.0, 0.0, -k])
    assert q @ om @ q == pytest.approx((q @ q) ** 2 / var_q, rel=1e-12)
    assert np.allclose(omth, 0.0)
    carried_information(theta, cov, 0.6, 0.02, omega, omth)  # with c_d carried
    assert omega[4] == pytest.approx(1.0 / (1e-4 + 0.02**2)) and omth[1] == pytest.approx(0.01 * omega[4])
    carried_information(np.array([0.1, 0.0, -0.5]), cov, 0.6, 0.02, omega, omth)  # degenerate: nothing
    assert not omega.any() and not omth.any()


def test_gmm_candidate_and_its_wald_statistic_match_numpy() -> None:
    from conftest import candidate_sums

    rc, es, z, phi, y = candidate_sums(CARRY, seed=7)
    old = np.array([-0.11, 0.02, 0.3])
    es[rl.ES_OTHETA : rl.ES_OTHETA + 3] = old
    p_old = np.diag([1e-4, 2e-4, 3e-4])
    es[rl.ES_OCOV : rl.ES_OCOV + 9] = p_old.ravel()
    carried_information(old, p_old.ravel(), rc[rl.RC_EQ_V + 2], 0.02, es[rl.ES_COMEGA : rl.ES_COMEGA + 9],
                        es[rl.ES_COMTH : rl.ES_COMTH + 3])
    es[rl.ES_SIGMA2], es[rl.ES_LRV] = 1e-4, 1.5
    wald = robust_change._candidate_wald(es, rc, rl.RC_EQ_V)
    s2 = 1.5e-4
    a, b, szz = z.T @ phi, z.T @ y, z.T @ z
    prior_info = np.diag(1.0 / rc[rl.RC_EQ_V + 6 : rl.RC_EQ_V + 9])
    omega = es[rl.ES_COMEGA : rl.ES_COMEGA + 9].reshape(3, 3)
    m = a.T @ np.linalg.solve(szz, a) / s2 + prior_info + omega
    rhs = a.T @ np.linalg.solve(szz, b) / s2 + prior_info @ old + es[rl.ES_COMTH : rl.ES_COMTH + 3]
    theta = np.linalg.solve(m, rhs)
    p_cand = np.linalg.inv(m)
    assert np.allclose(es[rl.ES_CTHETA : rl.ES_CTHETA + 3], theta, rtol=1e-9)
    assert np.allclose(es[rl.ES_CCOV : rl.ES_CCOV + 9], p_cand.ravel(), rtol=1e-9)
    d = theta - old
    assert wald == pytest.approx(d @ np.linalg.solve(p_cand + p_old, d), rel=1e-8)


CARRY = {'estimator.robust.change.carry': True}  # the default, named so the comparison with it off reads plainly
NO_CARRY = {'estimator.robust.change.carry': False}


def _changes(overrides: dict, cases, seeds):
    scenarios = [Scenario().with_overrides({**overrides, 'payload.mass_kg': a, 'payload.changes': f'{t}:{b}',
                                            'disturbance.seed': s})
                 for t, a, b in cases for s in seeds]
    return simulate_batch(scenarios)


def test_changes_early_and_late_never_give_a_wild_value() -> None:
    # The pseudo-observation build this replaces gave 0-190 kg for changes at 19-20 s.
    cases = [(t, a, b) for t in (10.0, 19.0, 20.0) for a, b in ((0.0, 10.0), (10.0, 0.0), (2.0, 8.0))]
    batch = _changes(CARRY, cases, range(7000, 7006))
    steps = [abs(b - a) for _, a, b in cases for _ in range(6)]
    for est, truth, step in zip(batch.estimates, batch.true_inertia, steps):
        assert np.all(np.isfinite(est.payload_kg)) and np.all(np.isfinite(est.mass_std_kg))
        assert -1.5 < est.payload_kg.min() and est.payload_kg.max() < 12.0, (est.payload_kg.min(), est.payload_kg.max())
        err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
        assert err[-1] <= 0.2 * step  # it went (most of the way) to the new payload


def _time_to_stay_within(batch, t_change: float) -> list[float]:
    times = []
    for est, truth in zip(batch.estimates, batch.true_inertia):
        err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
        bad = np.nonzero((est.time_s >= t_change) & (err > 0.5))[0]
        times.append(float(est.time_s[bad[-1]] - t_change) if len(bad) else 0.0)
    return times


def test_carrying_the_friction_ratios_follows_3_and_6_kg_changes_sooner() -> None:
    cases = [(30.0, a, b) for a, b in ((1.0, 4.0), (7.0, 4.0), (2.0, 8.0), (9.0, 3.0))]
    seeds = range(5200, 5206)
    with_carry = _time_to_stay_within(_changes(CARRY, cases, seeds), 30.0)
    without = _time_to_stay_within(_changes(NO_CARRY, cases, seeds), 30.0)
    assert np.median(with_carry) < np.median(without), (np.median(with_carry), np.median(without))
    assert np.mean(with_carry) <= 0.9 * np.mean(without), (np.mean(with_carry), np.mean(without))
    assert np.median(with_carry) <= 5.0
