"""Noise statistics of the robust estimator: the residuals' level and colour (`sums._long_run`).

The change test, the candidates and the drift check scale by sigma^2 lrv, from the forgetting sums
ES_SSE = sum e_t^2 and ES_LAGS = sum e_t e_{t-k} (k = 1..NW_LAGS) of the residuals e_t = y_t - p_t' theta_t,
each taken at the estimate of its time. Over the start the estimate climbs from the nominal robot (for
seconds with a heavy payload): the residuals of that climb are one-sided and correlated, and sums forgotten
over minutes keep them (taken so, the payload std at 20 s is 1.4x the RMS error at 10 kg, 1.1x at 1 kg).
Over the start (`robust.noise_start_s`) the blocks' rows (y, p) are kept in sums too; when it ends, those
give the start's residual sums at the theta of then,

    sum e_t(theta)^2       = S_yy - 2 theta' S_py + theta' S_pp theta
    sum e_t e_{t-k}(theta) = S_yy,k - theta' S_py,k - theta' S_yp,k + theta' S_pp,k theta

(S_py,k = sum p_t y_{t-k}, S_yp,k = sum y_t p_{t-k}, S_pp,k = sum p_t p_{t-k}', forgetting as the residual
sums), and what they differ by from the residuals as they came is kept (ES_NDIFF, forgetting on). The
published covariance's sigma^2 and lrv (ES_SIGMA2_OUT, ES_LRV_OUT) are those of the sums with that
difference; the tests keep theirs. The thresholds of the tests were set with the residuals as they came, and
a change the test has not found yet moves theta: minutes of old rows re-weighed at it would take the
change's misfit for noise colour. An alarm during the start ends it with no difference (its theta may be
mid-climb or the start of a change). A row whose residual is beyond CLIP_SIGMAS sigma counts scaled down to
that size, in both sums.

A commit makes the published statistics the new payload's (`commit_noise`). The residuals from the change
to its alarm were taken at the old estimate: one-sided and correlated, they doubled lrv (0.93 -> 2.2) for
as long as the sums remember. Beside each of `relocate`'s ring entries the noise sums are kept
(`push_noise_ring`); the alarm takes those since the change time it found (`noise_span_since`), and the
commit takes them out. What is left is all of the old payload, and is rescaled by (g_new / g_old)^2 with
g = theta[2], the torque's gain: the floor's disturbance is a torque and enters through that gain
(sigma^2 / g^2 is the same for payloads 0-10 kg within 2 %). The tests keep theirs here too.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.robust.layout import (CLIP_SIGMAS, ES_LAGS, ES_NAFTER, ES_NBLOCKS, ES_NCOUNT,
                                                        ES_NDIFF, ES_NDIFF_W, ES_NNW, ES_NOISE_RING, ES_NQ0, ES_NQL,
                                                        ES_NROWS, ES_NSPAN, ES_OTHETA, ES_RING_AT, ES_RING_BLOCKS,
                                                        ES_RING_COUNT, ES_RING_NEW, ES_SIGMA2, ES_SSE, ES_THETA,
                                                        N_RING, NC_BLOCKS, NC_LAGS, NC_NNW, NC_SIZE, NC_SSE, NQ_LAG,
                                                        NROW, NW_LAGS)

RATIO2_MAX = 16.0  # the noise's rescaling at a commit, bounded to [1/16, 16]


@kernel
def _quadratic(es: np.ndarray, q: int, t0: float, t1: float, t2: float) -> float:
    """S_yy - theta' (S_py + S_yp) + theta' S_pp theta of one lag's sums at `q` (NQ_LAG floats; lag 0: 13)."""
    th = (t0, t1, t2)
    lag0 = q == ES_NQ0
    acc = es[q]
    for i in range(3):
        acc -= th[i] * (2.0 * es[q + 1 + i] if lag0 else es[q + 1 + i] + es[q + 4 + i])
    pp = q + 4 if lag0 else q + 7
    for i in range(3):
        for j in range(3):
            acc += th[i] * es[pp + 3 * i + j] * th[j]
    return acc


@kernel
def start_sums_at_theta(es: np.ndarray, out: np.ndarray) -> None:
    """out = [sum e^2, sum e_t e_{t-k} for k = 1..NW_LAGS] of the start's rows at the current theta."""
    t0, t1, t2 = es[ES_THETA], es[ES_THETA + 1], es[ES_THETA + 2]
    out[0] = max(_quadratic(es, ES_NQ0, t0, t1, t2), 0.0)
    for k in range(NW_LAGS):
        out[1 + k] = _quadratic(es, ES_NQL + NQ_LAG * k, t0, t1, t2)


@kernel
def end_noise_start(es: np.ndarray, at_theta: bool) -> None:
    """End the start: ES_NDIFF = its rows' sums at the current theta less the residual sums (`at_theta`), or 0."""
    if es[ES_NAFTER] > 0.0:
        return
    if at_theta:
        start_sums_at_theta(es, es[ES_NDIFF : ES_NDIFF + 1 + NW_LAGS])
        es[ES_NDIFF] -= es[ES_SSE]
        for k in range(NW_LAGS):
            es[ES_NDIFF + 1 + k] -= es[ES_LAGS + k]
    es[ES_NAFTER] = 1.0


@kernel
def _add_start_row(es: np.ndarray, gamma: float, y: float, p: tuple[float, float, float], at: int) -> None:
    """The start: the row into the row sums, lag 0 and against each of the last NW_LAGS rows."""
    es[ES_NQ0] = gamma * es[ES_NQ0] + y * y
    for i in range(3):
        es[ES_NQ0 + 1 + i] = gamma * es[ES_NQ0 + 1 + i] + p[i] * y
        for j in range(3):
            es[ES_NQ0 + 4 + 3 * i + j] = gamma * es[ES_NQ0 + 4 + 3 * i + j] + p[i] * p[j]
    for k in range(NW_LAGS):  # ring slot (at - k) holds the row of block t-1-k
        r = ES_NROWS + NROW * ((at - k) % NW_LAGS)
        q = ES_NQL + NQ_LAG * k
        yk = es[r]
        es[q] = gamma * es[q] + y * yk
        for i in range(3):
            es[q + 1 + i] = gamma * es[q + 1 + i] + p[i] * yk
            es[q + 4 + i] = gamma * es[q + 4 + i] + y * es[r + 1 + i]
            for j in range(3):
                es[q + 7 + 3 * i + j] = gamma * es[q + 7 + 3 * i + j] + p[i] * es[r + 1 + j]
    es[ES_NCOUNT] += 1.0


@kernel
def add_noise_row(es: np.ndarray, gamma: float, start_blocks: float, y: float, p0: float, p1: float, p2: float,
                  e: float) -> None:
    """Add one block to the noise statistics: its residual `e` at the current theta and, over the start, its row.

    The start lasts `start_blocks` blocks (RC_NOISE_START_BLOCKS).
    """
    if es[ES_NAFTER] == 0.0 and es[ES_NCOUNT] >= start_blocks:
        end_noise_start(es, True)
    w = 1.0
    if es[ES_NNW] > 50.0 and es[ES_SIGMA2] > 0.0:  # a change's misfit must not inflate the noise level
        lim = CLIP_SIGMAS * math.sqrt(es[ES_SIGMA2])
        if abs(e) > lim:
            w = lim / abs(e)
    y, p, e = w * y, (w * p0, w * p1, w * p2), w * e
    es[ES_NNW] = gamma * es[ES_NNW] + 1.0
    es[ES_SSE] = gamma * es[ES_SSE] + e * e
    at = int(es[ES_RING_AT])
    for k in range(NW_LAGS):  # ring slot (at - k) holds block t-1-k
        es[ES_LAGS + k] = gamma * es[ES_LAGS + k] + e * es[ES_NROWS + NROW * ((at - k) % NW_LAGS) + 4]
    es[ES_NBLOCKS] += 1.0
    if es[ES_NAFTER] == 0.0:
        _add_start_row(es, gamma, y, p, at)
    else:
        for c in range(1 + NW_LAGS):
            es[ES_NDIFF + c] *= gamma
        es[ES_NDIFF_W] *= gamma
    at = (at + 1) % NW_LAGS
    r = ES_NROWS + NROW * at
    es[r] = y
    for i in range(3):
        es[r + 1 + i] = p[i]
    es[r + 4] = e
    es[ES_RING_AT] = at


@kernel
def push_noise_ring(es: np.ndarray) -> None:
    """After a block that made a `relocate` ring entry: the noise statistics as they stand, beside it (NC_*)."""
    if es[ES_RING_BLOCKS] != 0.0 or es[ES_RING_COUNT] == 0.0:
        return
    base = ES_NOISE_RING + int(es[ES_RING_NEW]) * NC_SIZE
    es[base + NC_BLOCKS] = es[ES_NBLOCKS]
    es[base + NC_NNW] = es[ES_NNW]
    es[base + NC_SSE] = es[ES_SSE]
    for k in range(NW_LAGS):
        es[base + NC_LAGS + k] = es[ES_LAGS + k]


@kernel
def noise_span_since(es: np.ndarray, k: int, gamma: float) -> None:
    """An alarm whose change time is the k-th newest ring entry: ES_NSPAN = the noise sums since then as they came.

    Since the entry (n noise rows ago): S_now - gamma^n S_then for the weight, sum e^2 and each lag's sum.
    """
    base = ES_NOISE_RING + ((int(es[ES_RING_NEW]) - k) % N_RING) * NC_SIZE
    f = gamma ** (es[ES_NBLOCKS] - es[base + NC_BLOCKS])
    es[ES_NSPAN + NC_BLOCKS] = 1.0
    es[ES_NSPAN + NC_NNW] = es[ES_NNW] - f * es[base + NC_NNW]
    es[ES_NSPAN + NC_SSE] = es[ES_SSE] - f * es[base + NC_SSE]
    for i in range(NW_LAGS):
        es[ES_NSPAN + NC_LAGS + i] = es[ES_LAGS + i] - f * es[base + NC_LAGS + i]


@kernel
def commit_noise(es: np.ndarray) -> None:
    """A commit: the published noise statistics of the new payload (theta the candidate's, ES_OTHETA the old).

    The alarm's span (the change's misfit as it came, `noise_span_since`) leaves them, and what is left,
    all from the old payload, is rescaled by (g_new / g_old)^2 with g = theta[2], the torque's gain: the
    floor's disturbance is a torque and enters through the same gain (sigma^2 / g^2 is the same for
    payloads 0-10 kg within 2 %).
    """
    g_old, g_new = es[ES_OTHETA + 2], es[ES_THETA + 2]
    ratio2 = (g_new / g_old) ** 2 if g_old != 0.0 and math.isfinite(g_new / g_old) else 1.0
    ratio2 = min(max(ratio2, 1.0 / RATIO2_MAX), RATIO2_MAX)
    span = 1.0 if es[ES_NSPAN + NC_BLOCKS] > 0.0 else 0.0
    es[ES_NDIFF_W] -= span * es[ES_NSPAN + NC_NNW]
    es[ES_NDIFF] = ratio2 * (es[ES_SSE] + es[ES_NDIFF] - span * es[ES_NSPAN + NC_SSE]) - es[ES_SSE]
    for i in range(NW_LAGS):
        es[ES_NDIFF + 1 + i] = (ratio2 * (es[ES_LAGS + i] + es[ES_NDIFF + 1 + i] - span * es[ES_NSPAN + NC_LAGS + i])
                                - es[ES_LAGS + i])
    es[ES_NSPAN + NC_BLOCKS] = 0.0


@kernel
def drop_noise_span(es: np.ndarray) -> None:
    """A dropped candidate: its alarm's span was no change, and stays."""
    es[ES_NSPAN + NC_BLOCKS] = 0.0
