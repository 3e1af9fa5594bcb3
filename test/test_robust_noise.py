"""Early noise statistics of the robust estimator (issue 8): the noise level at the current estimate.

An estimate still far off in the first seconds leaves large block residuals in the running residual
sums; with 120 s of memory (and frozen while a false alarm's candidate is open) they kept the yaw
equation's sigma^2 and J_t's std inflated for tens of seconds on some seeds.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation import robust as rb
from evarobot_lowlevel.estimation.estimator import EstimatorState
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario


def _fed_state(blocks: int, theta_true: np.ndarray, noise: float, seed: int):
    """A v-equation state fed `blocks` random blocks through `_equation_block`; returns (rc, es, phi, y)."""
    rng = np.random.default_rng(seed)
    sc = Scenario()
    st = EstimatorState(sc.estimator, sc.estimator_model())
    rc, es = st.rc, st.eq_v
    z = rng.standard_normal((blocks, 3))
    phi = z + 0.3 * rng.standard_normal((blocks, 3))
    y = phi @ theta_true + noise * rng.standard_normal(blocks)
    for k in range(blocks):
        rb._equation_block(es, rc, rb.RC_EQ_V, rc[rb.RC_FLOOR_V], y[k], *phi[k], *z[k])
    return rc, es, phi, y


def test_noise_level_at_the_current_estimate_is_the_forgotten_residual_mean_square() -> None:
    """Kernel against the readable formulation: sum gamma^(n-k) (y_k - phi_k' theta)^2 / (sum gamma^(n-k) - 3)."""
    rc, es, phi, y = _fed_state(400, np.array([-0.1, 0.02, 0.4]), 0.01, seed=7)
    theta = es[rb.ES_THETA : rb.ES_THETA + 3].copy()
    w = rc[rb.RC_GAMMA] ** np.arange(len(y) - 1, -1, -1)
    expected = np.sum(w * (y - phi @ theta) ** 2) / (np.sum(w) - 3.0)
    assert rb.fit_sigma2(es, 1.0) == pytest.approx(expected, rel=1e-9)
    # at a theta off by a known amount, the misfit adds exactly its mean square
    es[rb.ES_THETA : rb.ES_THETA + 3] = theta + (0.0, 0.0, 0.05)
    expected_off = np.sum(w * (y - phi @ (theta + (0.0, 0.0, 0.05))) ** 2) / (np.sum(w) - 3.0)
    assert rb.fit_sigma2(es, 1.0) == pytest.approx(expected_off, rel=1e-9)
    assert expected_off > 2.0 * expected


def test_noise_level_waits_for_enough_independent_blocks() -> None:
    _, es, _, _ = _fed_state(40, np.array([-0.1, 0.02, 0.4]), 0.01, seed=8)
    assert rb.fit_sigma2(es, 1.0) == -1.0  # too few blocks: only the running level counts
    _, es, _, _ = _fed_state(300, np.array([-0.1, 0.02, 0.4]), 0.01, seed=8)
    assert rb.fit_sigma2(es, 1.0) > 0.0
    assert rb.fit_sigma2(es, 10.0) == -1.0  # held noise: 300 blocks are only 30 independent ones


def test_running_noise_level_is_capped_at_a_multiple_of_the_level_at_the_estimate() -> None:
    rc, es, _, _ = _fed_state(300, np.array([-0.1, 0.02, 0.4]), 0.01, seed=9)
    sse = es[rb.ES_SSE]
    rb._solve(es, rc, rb.RC_EQ_V)  # the level of the sums as they are after the last block's residual
    assert es[rb.ES_SSE] == sse and es[rb.ES_SIGMA2] == sse / (es[rb.ES_NNW] - 3.0)  # ordinary noise: untouched
    fit = rb.fit_sigma2(es, 1.0)
    assert fit == pytest.approx(1e-4, rel=0.3)  # the noise put in (0.01^2)
    # the first blocks' residuals at the nominal prior keep the running level higher, within the cap
    assert fit < es[rb.ES_SIGMA2] <= rb.FIT_REPAIR * fit
    lrv = rb._long_run(es)
    # residuals of an estimate far off left in the running sums (as in the first seconds): 100x the level
    es[rb.ES_SSE] *= 100.0
    es[rb.ES_LAGS : rb.ES_LAGS + rb.NW_LAGS] *= 100.0
    rb._solve(es, rc, rb.RC_EQ_V)
    assert es[rb.ES_SIGMA2] == pytest.approx(rb.FIT_REPAIR * fit, rel=1e-12)  # capped
    assert es[rb.ES_LRV] == pytest.approx(lrv, rel=1e-12)  # the colour kept
    # under FIT_REPAIR times the level, nothing is touched
    es[rb.ES_SSE] *= 0.9
    before = es[rb.ES_SSE]
    rb._solve(es, rc, rb.RC_EQ_V)
    assert es[rb.ES_SSE] == before


def test_early_estimate_far_off_does_not_inflate_the_yaw_std_for_long() -> None:
    """bench_adaptive's 45 s eight, 10 kg at 0.1 m: seed 41 had J_t's std at 1.40 kg m^2 at 8 s and 1.35 at 15 s
    (25-35x the median seed, 0.056 and 0.042) before the noise level was re-evaluated at the current estimate;
    it stays within a few times the median seed's now. Seeds 40 and 97 are ordinary ones."""
    seeds = (41, 40, 97)
    scs = [Scenario().with_overrides({'controller.feedforward': 'adaptive', 'payload.mass_kg': 10.0,
                                      'payload.com_x_m': -0.1, 'trajectory.period_s': 45.0, 'disturbance.seed': s})
           for s in seeds]
    res = simulate_batch(scs)
    for seed, est, truth in zip(seeds, res.estimates, res.true_inertia):
        j_true = truth[0].inertia_kg_m2
        for t in (8.0, 15.0):
            k = int(np.searchsorted(est.time_s, t))
            std, err = est.inertia_std_kg_m2[k], abs(est.inertia_kg_m2[k] - j_true)
            assert std < 0.25, (seed, t, std)
            assert err <= 2.5 * std, (seed, t, err, std)  # still honest: the truth inside
