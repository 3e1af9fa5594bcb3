"""The published interval's score variance with the instruments' own lags (heteroskedasticity and autocorrelation).

The estimate's error is A^-1 sum_t g^(n-t) z_t e_t. With the residuals' autocovariance gamma_e(k) its variance is

    A^-1 [ sum_t sum_s g^(n-t) g^(n-s) z_t z_s' gamma_e(t - s) ] A^-T
      = sigma^2 A^-1 U A^-T,   U = S_zz + sum_k r_k (T_k + T_k'),   T_k = sum_t g^(2(n-t)+k) z_t z_{t-k}',

r_k = gamma_e(k) / sigma^2 the residuals' autocorrelations over NW_LAGS lags. With instruments that change
slowly against the noise's memory (the figure eight's reference over 0.64 s) T_k = S_zz and U = u S_zz,
u = 1 + 2 sum_k r_k: the scalar form the tests take, there with Newey-West's Bartlett weights (lrv, `sums._long_run`).
A fast excitation (2-4 Hz) in z against a disturbance held for 200 ms is not that: the held force's correlated
blocks meet instruments of both signs, and lrv S_zz overstates the score's variance about fourfold. The
instruments are the reference's, independent of the noise, so the two factor. The published covariance takes
S_eff = (lrv / u) U: U's shape, at the level the scalar form has for slow instruments (the Bartlett weights
themselves, in U, would smooth the noise's spectrum over the excitation's frequencies). T_k are kept with the
estimate's forgetting and a commit's discount, from every block (`add_lags`); `effective_szz`, called where
the statistics are solved, writes S_eff for `sums.estimate_covariance`. Where the noise has no memory beyond
a block or two (lrv < COLOURED_LRV) the lag terms would add only their estimates' own noise (on the default
floor with the excitation on they widened the interval to 98.5 % coverage); there, and where U is not
positive definite, u is not positive or lrv is clamped, S_eff = lrv S_zz.
"""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.robust.layout import (ES_LAGS, ES_LRV_OUT, ES_NDIFF, ES_SSE, ES_SZZ, ES_SZZ_EFF,
                                                        ES_TZZ, ES_ZRING, ES_ZRING_AT, ES_ZRING_COUNT, NW_LAGS)


COLOURED_LRV = 2.0  # the published long-run factor from which the instruments' lags are taken


@kernel
def add_lags(es: np.ndarray, gamma: float, z0: float, z1: float, z2: float) -> None:
    """One block's instrument z into the lag sums T_k (k = 1..NW_LAGS) and the ring of the last z."""
    at = int(es[ES_ZRING_AT])
    have = int(es[ES_ZRING_COUNT])
    g2 = gamma * gamma
    gk = gamma
    for k in range(have):  # ring slot (at - k) holds block t-1-k
        t = ES_TZZ + 9 * k
        r = ES_ZRING + 3 * ((at - k + NW_LAGS) % NW_LAGS)
        a0, a1, a2 = gk * es[r], gk * es[r + 1], gk * es[r + 2]
        es[t] = g2 * es[t] + z0 * a0
        es[t + 1] = g2 * es[t + 1] + z0 * a1
        es[t + 2] = g2 * es[t + 2] + z0 * a2
        es[t + 3] = g2 * es[t + 3] + z1 * a0
        es[t + 4] = g2 * es[t + 4] + z1 * a1
        es[t + 5] = g2 * es[t + 5] + z1 * a2
        es[t + 6] = g2 * es[t + 6] + z2 * a0
        es[t + 7] = g2 * es[t + 7] + z2 * a1
        es[t + 8] = g2 * es[t + 8] + z2 * a2
        gk *= gamma
    at = (at + 1) % NW_LAGS
    es[ES_ZRING + 3 * at] = z0
    es[ES_ZRING + 3 * at + 1] = z1
    es[ES_ZRING + 3 * at + 2] = z2
    es[ES_ZRING_AT] = at
    es[ES_ZRING_COUNT] = min(have + 1, NW_LAGS)


@kernel
def discount_lags(es: np.ndarray, kappa: float) -> None:
    """A commit keeps kappa of the old data: the lag sums as S_zz (kappa^2)."""
    for i in range(9 * NW_LAGS):
        es[ES_TZZ + i] *= kappa * kappa


@kernel
def _positive_definite(m: np.ndarray, at: int) -> bool:
    """Leading minors of the 3x3 block m[at : at + 9] all positive."""
    a, b, c = m[at], m[at + 1], m[at + 2]
    d, e, f = m[at + 3], m[at + 4], m[at + 5]
    g, h, i = m[at + 6], m[at + 7], m[at + 8]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return a > 0.0 and a * e - b * d > 0.0 and det > 0.0


@kernel
def effective_szz(es: np.ndarray) -> None:
    """ES_SZZ_EFF = (lrv / u) (S_zz + sum_k w_k r_k (T_k + T_k')), r_k the published autocorrelations, w_k flat-top
    (1 up to half the lags, then Bartlett's slope twice), u = 1 + 2 sum_k w_k r_k; else lrv S_zz."""
    lrv = es[ES_LRV_OUT]
    if lrv < COLOURED_LRV:  # memory within a block or two: the lag terms would add only their own noise
        for i in range(9):
            es[ES_SZZ_EFF + i] = lrv * es[ES_SZZ + i]
        return
    sse = es[ES_SSE] + es[ES_NDIFF]
    for i in range(9):
        es[ES_SZZ_EFF + i] = es[ES_SZZ + i]
    u = 1.0
    bartlett = 1.0
    if sse > 0.0:
        for k in range(NW_LAGS):
            rk = (es[ES_LAGS + k] + es[ES_NDIFF + 1 + k]) / sse
            taper = 1.0 - (k + 1.0) / (NW_LAGS + 1.0)
            wr = min(1.0, 2.0 * taper) * rk  # flat-top: every lag within half the window at its full weight
            u += 2.0 * wr
            bartlett += 2.0 * taper * rk
            t = ES_TZZ + 9 * k
            for i in range(3):
                for j in range(3):
                    es[ES_SZZ_EFF + 3 * i + j] += wr * (es[t + 3 * i + j] + es[t + 3 * j + i])
    clamped = bartlett < 0.5 or bartlett > NW_LAGS + 1.0
    if clamped or u <= 0.0 or not _positive_definite(es, ES_SZZ_EFF):
        for i in range(9):
            es[ES_SZZ_EFF + i] = lrv * es[ES_SZZ + i]
        return
    for i in range(9):
        es[ES_SZZ_EFF + i] *= lrv / u
