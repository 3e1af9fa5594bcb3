"""The published score variance with the instruments' lags (`estimation/robust/hac.py`) against numpy.

T_k = sum_t g^(2(n-t)+k) z_t z_{t-k}' from the instruments themselves; U = S_zz + sum_k r_k (T_k + T_k') and
S_eff = (lrv / u) U, u = 1 + 2 sum r_k, from the row's residual sums; with slow instruments S_eff is lrv S_zz,
and with fast ones against a held (correlated) noise sigma^2 U is the variance of sum z_t e_t over many draws.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation.robust import hac
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import sums as rs

pytestmark = pytest.mark.timeout(300)
K = rl.NW_LAGS
FLAT = np.minimum(1.0, 2.0 * (1.0 - np.arange(1, K + 1) / (K + 1.0)))  # the flat-top weights of `hac`


def _feed(z: np.ndarray, gamma: float) -> np.ndarray:
    """A row with S_zz (forgetting g^2, as the estimator) and the lag sums of these instruments."""
    es = np.zeros(rl.ES_SIZE)
    for zt in z:
        es[rl.ES_SZZ : rl.ES_SZZ + 9] = gamma**2 * es[rl.ES_SZZ : rl.ES_SZZ + 9] + np.outer(zt, zt).ravel()
        hac.add_lags(es, gamma, *zt)
    return es


def _numpy_lags(z: np.ndarray, gamma: float) -> np.ndarray:
    n = len(z)
    out = np.zeros((K, 3, 3))
    for k in range(1, K + 1):
        for t in range(k, n):
            out[k - 1] += gamma ** (2 * (n - 1 - t) + k) * np.outer(z[t], z[t - k])
    return out


@pytest.mark.parametrize('gamma', [1.0, 0.999])
def test_the_lag_sums_are_those_of_the_instruments(gamma: float) -> None:
    z = np.random.default_rng(4).standard_normal((90, 3))
    es = _feed(z, gamma)
    np.testing.assert_allclose(es[rl.ES_TZZ : rl.ES_TZZ + 9 * K].reshape(K, 3, 3), _numpy_lags(z, gamma),
                               rtol=1e-10, atol=1e-12)


def _with_residual_sums(es: np.ndarray, e: np.ndarray) -> None:
    es[rl.ES_SSE] = e @ e
    for k in range(1, K + 1):
        es[rl.ES_LAGS + k - 1] = e[k:] @ e[:-k]
    es[rl.ES_LRV] = es[rl.ES_LRV_OUT] = rs._long_run(es, True)


def test_the_effective_szz_is_its_formula_and_lrv_szz_for_slow_instruments() -> None:
    rng = np.random.default_rng(5)
    n = 4000
    e = np.repeat(rng.standard_normal(n // 10), 10)  # held over 10 blocks: lrv about 6
    fast = np.stack([np.sin(2 * np.pi * np.arange(n) / 8.0), rng.standard_normal(n), np.ones(n)], axis=1)
    es = _feed(fast, 1.0)
    _with_residual_sums(es, e)
    hac.effective_szz(es)
    r = es[rl.ES_LAGS : rl.ES_LAGS + K] / es[rl.ES_SSE]
    lags = _numpy_lags(fast, 1.0)
    wr = FLAT * r
    want = es[rl.ES_LRV_OUT] / (1.0 + 2.0 * wr.sum()) * (fast.T @ fast + sum(wr[k] * (lags[k] + lags[k].T)
                                                                               for k in range(K)))
    np.testing.assert_allclose(es[rl.ES_SZZ_EFF : rl.ES_SZZ_EFF + 9].reshape(3, 3), want, rtol=1e-9)
    assert want[0, 0] < 0.5 * es[rl.ES_LRV_OUT] * (fast[:, 0] @ fast[:, 0])  # a fast instrument: far under lrv S_zz
    slow = np.stack([np.sin(2 * np.pi * np.arange(n) / 3000.0), np.cos(2 * np.pi * np.arange(n) / 2000.0),
                     np.ones(n)], axis=1)
    es = _feed(slow, 1.0)
    _with_residual_sums(es, e)
    hac.effective_szz(es)
    scalar = es[rl.ES_LRV_OUT] * es[rl.ES_SZZ : rl.ES_SZZ + 9]
    np.testing.assert_allclose(es[rl.ES_SZZ_EFF : rl.ES_SZZ_EFF + 9], scalar, rtol=0.03, atol=0.01 * scalar.max())


def test_the_sandwich_with_it_is_the_spread_of_the_score() -> None:
    """Var(sum z_t e_t) over 400 draws of a held noise: sigma^2 U (per draw) within 15 %, sigma^2 lrv S_zz far off."""
    rng = np.random.default_rng(6)
    n = 6000  # the estimator's sums hold about 120 s of 20 ms blocks
    z = np.stack([np.sin(2 * np.pi * np.arange(n) / 12.0), np.cos(2 * np.pi * np.arange(n) / 7.0), np.ones(n)],
                 axis=1)
    es = _feed(z, 1.0)
    scores, eff, scalar = [], [], []
    for _ in range(400):
        e = np.repeat(rng.standard_normal(n // 10 + 1), 10)[:n]
        scores.append(z.T @ e)
        _with_residual_sums(es, e)
        hac.effective_szz(es)
        wr = FLAT * es[rl.ES_LAGS : rl.ES_LAGS + K] / es[rl.ES_SSE]
        u = 1.0 + 2.0 * wr.sum()
        eff.append(es[rl.ES_SZZ_EFF] * u / es[rl.ES_LRV_OUT] * es[rl.ES_SSE] / n)
        scalar.append(es[rl.ES_LRV_OUT] * es[rl.ES_SZZ] * es[rl.ES_SSE] / n)
    spread = np.var(np.array(scores)[:, 0])
    assert np.mean(eff) == pytest.approx(spread, rel=0.15)
    assert np.mean(scalar) > 2.0 * spread


def test_white_noise_keeps_the_scalar_form() -> None:
    """No memory beyond a block (lrv under hac.COLOURED_LRV): S_eff is lrv S_zz, bit for bit, fast instruments too."""
    rng = np.random.default_rng(7)
    n = 6000
    z = np.stack([np.sin(2 * np.pi * np.arange(n) / 12.0), rng.standard_normal(n), np.ones(n)], axis=1)
    es = _feed(z, 1.0)
    _with_residual_sums(es, rng.standard_normal(n))
    assert es[rl.ES_LRV_OUT] < hac.COLOURED_LRV
    hac.effective_szz(es)
    scalar = es[rl.ES_LRV_OUT] * es[rl.ES_SZZ : rl.ES_SZZ + 9]
    np.testing.assert_array_equal(es[rl.ES_SZZ_EFF : rl.ES_SZZ_EFF + 9], scalar)
