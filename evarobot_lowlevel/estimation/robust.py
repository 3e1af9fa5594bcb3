"""Robust estimator: block-summed instrumental variables with regularised forgetting and change test.

Closed-loop identification (docs/model.md): the PI answers the unmeasured disturbance torque, so the
measured torque correlates with the equation error and least squares is biased. Here each equation
of (24) is summed over blocks of `block_s` (so the held disturbance leaves nearly white block errors)
and solved by instrumental variables built from the commanded reference, which the disturbance does
not touch:

    v-equation:  dv/dt = c_v v + c_d (-w^2) + c_m (tau_r + tau_l)       instruments v_ref, -w_ref^2, dv_ref/dt
    w-equation:  dw/dt = c_w w + c_j (v w)  + c_t (tau_r - tau_l)       instruments w_ref, v_ref w_ref, dw_ref/dt

with c_m = 1/(r m_eff), c_d = m d / m_eff, c_t = L/(2 r J_eff), c_j = m d / J_eff (eq. 24). The
nominal robot is a weak prior that is never forgotten, so unexcited directions fall back to it
instead of winding up.

Noise: the residuals' level (sigma^2, from sums with residuals clipped at CLIP_SIGMAS) and colour
(long-run variance factor, Newey-West over NW_LAGS lags) are estimated online, so a rougher floor
raises the variances instead of an alarm. Covariances (`covariance`) are the IV sandwich scaled by
both, plus the prior's share.

Payload changes: a score test on the recent window (scaled by the same noise level and colour)
raises an alarm; the current estimate is kept as the old hypothesis and a candidate is estimated
from the data since the alarm. The candidate becomes the output only while its Wald statistic
against the old estimate holds, and replaces the old data only when it is clearly better
supported (`_change_test`); an alarm that was not a change costs nothing, and the output never
falls back to the prior.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import cold_kernel, kernel
from evarobot_lowlevel.estimation.linalg import inv3

# Block state.
BS_COUNT, BS_HAVE, BS_PREV, BS_PREV_REF, BS_START = 0, 1, 2, 6, 8  # PREV: v, w, tau_sum, tau_diff; REF: v, w
BS_ACC_PV, BS_ACC_PW, BS_ACC_ZV, BS_ACC_ZW = 12, 15, 18, 20  # time integrals over the block (s x signal)
BS_E_V, BS_E_W, BS_NBLOCKS, BS_HOLDOFF, BS_CHANGES, BS_STAT = 22, 23, 24, 25, 26, 27
BS_OVER = 28  # consecutive blocks with the change statistic over its threshold
BS_CAND = 29  # blocks since the candidate (new-payload hypothesis) started, 0 = none
BS_WALD = 30  # Wald statistic of candidate against the old estimate (both equations)
BS_WALD_OVER = 31  # consecutive blocks with the Wald statistic over its threshold
BS_ALARMS = 32  # change alarms raised (candidates started), accepted or not
BS_USE = 33  # 1 while the candidate is the better-supported hypothesis (it is the output)
BS_SPAN = 34  # length of the open block (s), from the samples' stamps
BS_SIZE = 35

NW_LAGS = 32  # Newey-West lags of the residuals' long-run variance (0.64 s at 20 ms blocks)

# Per-equation state.
ES_SZP, ES_SZY, ES_SZZ, ES_THETA = 0, 9, 12, 21
ES_SSE, ES_NW, ES_NNW, ES_EPREV = 24, 25, 26, 27  # NNW: weight of the noise statistics (SSE, lags)
ES_G, ES_H, ES_STAT, ES_SIGMA2, ES_LRV = 28, 31, 40, 41, 42
ES_WORK = 43  # scratch: 3x3 A, A^-1, H^-1 and a 3-vector
ES_LAGS = ES_WORK + 30  # forgetting-weighted sums e_t e_{t-k}, k = 1..NW_LAGS
ES_RING = ES_LAGS + NW_LAGS  # the last NW_LAGS residuals, newest at ES_RING_AT
ES_RING_AT = ES_RING + NW_LAGS
ES_WSZP = ES_RING_AT + 1  # recent data (`change_seed_s`): S_zphi, S_zy, S_zz, weight
ES_WSZY, ES_WSZZ, ES_WNW = ES_WSZP + 9, ES_WSZP + 12, ES_WSZP + 21
ES_CSZP = ES_WNW + 1  # candidate: data since the alarm (seeded with the recent window)
ES_CSZY, ES_CSZZ, ES_CNW, ES_CTHETA = ES_CSZP + 9, ES_CSZP + 12, ES_CSZP + 21, ES_CSZP + 22
ES_OTHETA, ES_OCOV = ES_CTHETA + 3, ES_CTHETA + 6  # old hypothesis at the alarm, and its covariance
ES_CCOV = ES_OCOV + 9  # candidate covariance
ES_FROZEN = ES_CCOV + 9  # 1 while a candidate is open: the noise statistics keep their pre-alarm values
ES_SIZE = ES_FROZEN + 1

# Configuration.
RC_B, RC_H, RC_GAMMA, RC_CD_GAMMA, RC_CD_THR, RC_DISCOUNT, RC_HOLDOFF = range(7)
RC_EQ_V, RC_EQ_W = 7, 16  # each: theta0 (3), lambda diag (3), prior variance (3)
RC_FLOOR_V, RC_FLOOR_W = 25, 26  # residual variance floors of the change test
RC_ACCEPT, RC_ACCEPT_BLOCKS, RC_CAND_MAX = 27, 28, 29  # candidate: Wald threshold, persistence, life
RC_COMMIT = 30  # Wald statistic that replaces the old estimate at once
RC_SEED_GAMMA = 31  # forgetting of the recent data a candidate starts from
RC_COMMIT_BLOCKS = 32  # blocks the candidate must stay the output before it replaces the old estimate
RC_BLOCK_S = 33  # block length (s): a block closes at the first sample within half an interval of it
RC_SIZE = 34
CLIP_SIGMAS = 3.5  # residuals beyond this many sigma count only this much in the noise statistics
CD_RIDGE = 0.1  # relative ridge on the change test's window information
CD_PERSIST_BLOCKS = 10  # blocks in a row over the threshold before an alarm is raised


@kernel
def _long_run(es: np.ndarray) -> float:
    """Long-run variance factor of the residuals (Newey-West, Bartlett weights over NW_LAGS lags).

    lrv = 1 + 2 sum_k (1 - k/(K+1)) r_k, r_k = sum e_t e_{t-k} / sum e_t^2: the variance of a sum of
    n correlated residuals is n sigma^2 lrv. Bounded to [0.5, K + 1].
    """
    sse = es[ES_SSE]
    if sse <= 0.0:
        return 1.0
    acc = 0.0
    for k in range(NW_LAGS):
        acc += (1.0 - (k + 1.0) / (NW_LAGS + 1.0)) * es[ES_LAGS + k]
    return min(max(1.0 + 2.0 * acc / sse, 0.5), NW_LAGS + 1.0)


@kernel
def _sandwich(szp: np.ndarray, szz: np.ndarray, lam: np.ndarray, prior_var: np.ndarray, scale: float,
              a: np.ndarray, ainv: np.ndarray, out: np.ndarray) -> bool:
    """out = scale A^-1 S_zz A^-T + A^-1 Lambda Sigma_0 Lambda A^-T with A = S_zphi + Lambda; False if singular."""
    for i in range(9):
        a[i] = szp[i]
    for i in range(3):
        a[4 * i] += lam[i]
    if inv3(a, ainv) == 0.0:
        return False
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for p in range(3):
                for q in range(3):
                    acc += ainv[3 * i + p] * szz[3 * p + q] * ainv[3 * j + q]
            prior = 0.0
            for p in range(3):
                prior += ainv[3 * i + p] * lam[p] * lam[p] * prior_var[p] * ainv[3 * j + p]
            out[3 * i + j] = scale * acc + prior
    return True


@kernel
def _solve_sums(szp: np.ndarray, szy: np.ndarray, lam: np.ndarray, theta0: np.ndarray, a: np.ndarray,
                ainv: np.ndarray, theta: np.ndarray) -> bool:
    """theta = (S_zphi + Lambda)^-1 (S_zy + Lambda theta0); False (theta untouched) if singular or not finite."""
    for i in range(9):
        a[i] = szp[i]
    for i in range(3):
        a[4 * i] += lam[i]
    if inv3(a, ainv) == 0.0:
        return False
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    for j in range(3):
        b = szy[j] + lam[j] * theta0[j]
        t0 += ainv[j] * b
        t1 += ainv[3 + j] * b
        t2 += ainv[6 + j] * b
    if not math.isfinite(t0 + t1 + t2):
        return False
    theta[0], theta[1], theta[2] = t0, t1, t2
    return True


@kernel
def _solve(es: np.ndarray, rc: np.ndarray, eq: int) -> None:
    """theta = (S_zphi + Lambda)^-1 (S_zy + Lambda theta0); residual variance and long-run factor.

    The covariance is not needed on the 1 kHz path: `covariance` computes it from a state row.
    """
    w = es[ES_WORK : ES_WORK + 27]
    _solve_sums(es[ES_SZP : ES_SZP + 9], es[ES_SZY : ES_SZY + 3], rc[eq + 3 : eq + 6], rc[eq : eq + 3],
                w[0:9], w[9:18], es[ES_THETA : ES_THETA + 3])
    dof = es[ES_NNW] - 3.0
    es[ES_SIGMA2] = es[ES_SSE] / dof if dof > 1.0 else 0.0
    es[ES_LRV] = _long_run(es)


@kernel
def _covariance_rows(rows: np.ndarray, lam: np.ndarray, prior_var: np.ndarray, out: np.ndarray) -> None:
    """Fill `out` (n, 9) with the covariance of each equation-state row (see `covariance`)."""
    a = np.empty(9)
    ainv = np.empty(9)
    for n in range(rows.shape[0]):
        row = rows[n]
        scale = row[ES_SIGMA2] * row[ES_LRV]
        if not _sandwich(row[ES_SZP : ES_SZP + 9], row[ES_SZZ : ES_SZZ + 9], lam, prior_var, scale, a, ainv,
                         out[n]):
            out[n, :] = np.nan


def covariance(eq_rows: np.ndarray, rc: np.ndarray, eq: int) -> np.ndarray:
    """Covariance rows (n, 9) of theta from equation-state rows (n, ES_SIZE): IV sandwich + prior share.

    cov = sigma^2 lrv A^-1 S_zz A^-T + A^-1 Lambda Sigma_0 Lambda A^-T,  A = S_zphi + Lambda,
    with lrv the residuals' long-run variance factor (`_long_run`).
    """
    rows = np.ascontiguousarray(np.atleast_2d(eq_rows), dtype=np.float64)
    out = np.empty((rows.shape[0], 9))
    _covariance_rows(rows, np.ascontiguousarray(rc[eq + 3 : eq + 6]), np.ascontiguousarray(rc[eq + 6 : eq + 9]), out)
    return out


@kernel
def _equation_block(es: np.ndarray, rc: np.ndarray, eq: int, floor: float, y: float,
                    p0: float, p1: float, p2: float, z0: float, z1: float, z2: float) -> float:
    """Add one block (output y, regressor p, instrument z); returns the change-test statistic.

    The statistic is the score test of the current theta on the recent window,
    g' H^-1 g / (sigma^2 lrv) with g = sum z e, H = sum z z' (forgetting over `change_window_s`):
    chi-square(3) when nothing changed, whatever the disturbance's level (sigma^2) and colour (lrv).
    """
    th = es[ES_THETA : ES_THETA + 3]
    e_prior = y - (p0 * th[0] + p1 * th[1] + p2 * th[2])
    cdg = rc[RC_CD_GAMMA]
    z = (z0, z1, z2)
    p = (p0, p1, p2)
    for i in range(3):
        es[ES_G + i] = cdg * es[ES_G + i] + z[i] * e_prior
        for j in range(3):
            es[ES_H + 3 * i + j] = cdg * es[ES_H + 3 * i + j] + z[i] * z[j]
    stat = 0.0
    # A variance floor keeps model error (not noise) from looking like a change in noise-free runs.
    scale = max(es[ES_SIGMA2], floor) * es[ES_LRV]
    hinv = es[ES_WORK + 18 : ES_WORK + 27]
    # Within one window the instruments can be nearly collinear (v_ref barely moves, so w_ref and
    # v_ref*w_ref align); a ridge of 10 % of the diagonal keeps H^-1 from amplifying model error.
    hreg = es[ES_WORK : ES_WORK + 9]
    for i in range(9):
        hreg[i] = es[ES_H + i]
    for i in range(3):
        hreg[4 * i] *= 1.0 + CD_RIDGE
    if scale > 0.0 and inv3(hreg, hinv) != 0.0:
        for i in range(3):
            for j in range(3):
                stat += es[ES_G + i] * hinv[3 * i + j] * es[ES_G + j]
        stat /= scale
    es[ES_STAT] = stat
    gamma, sg = rc[RC_GAMMA], rc[RC_SEED_GAMMA]
    for i in range(3):
        es[ES_SZY + i] = gamma * es[ES_SZY + i] + z[i] * y
        es[ES_WSZY + i] = sg * es[ES_WSZY + i] + z[i] * y
        es[ES_CSZY + i] += z[i] * y
        for j in range(3):
            zp, zz = z[i] * p[j], z[i] * z[j]
            es[ES_SZP + 3 * i + j] = gamma * es[ES_SZP + 3 * i + j] + zp
            es[ES_SZZ + 3 * i + j] = gamma * gamma * es[ES_SZZ + 3 * i + j] + zz
            es[ES_WSZP + 3 * i + j] = sg * es[ES_WSZP + 3 * i + j] + zp
            es[ES_WSZZ + 3 * i + j] = sg * sg * es[ES_WSZZ + 3 * i + j] + zz
            es[ES_CSZP + 3 * i + j] += zp
            es[ES_CSZZ + 3 * i + j] += zz
    es[ES_NW] = gamma * es[ES_NW] + 1.0
    es[ES_WNW] = sg * es[ES_WNW] + 1.0
    es[ES_CNW] += 1.0
    _solve(es, rc, eq)
    e_post = y - (p0 * th[0] + p1 * th[1] + p2 * th[2])
    if es[ES_FROZEN] == 0.0:  # a change's misfit is neither noise level nor colour
        _add_residual(es, gamma, e_post)
    return stat


@kernel
def _add_residual(es: np.ndarray, gamma: float, e: float) -> None:
    """Residual sums of the noise level (sum e^2) and colour (sum e_t e_{t-k}, k = 1..NW_LAGS)."""
    if es[ES_NNW] > 50.0 and es[ES_SIGMA2] > 0.0:  # a change's misfit must not inflate the noise level
        lim = CLIP_SIGMAS * math.sqrt(es[ES_SIGMA2])
        e = min(max(e, -lim), lim)
    es[ES_NNW] = gamma * es[ES_NNW] + 1.0
    es[ES_SSE] = gamma * es[ES_SSE] + e * e
    at = int(es[ES_RING_AT])
    for k in range(NW_LAGS):  # ring slot (at - k) holds e_{t-1-k}
        es[ES_LAGS + k] = gamma * es[ES_LAGS + k] + e * es[ES_RING + (at - k) % NW_LAGS]
    at = (at + 1) % NW_LAGS
    es[ES_RING + at] = e
    es[ES_RING_AT] = at
    es[ES_EPREV] = e


@kernel
def _start_candidate(es: np.ndarray, rc: np.ndarray, eq: int) -> None:
    """Alarm: keep the current estimate as the old hypothesis; the candidate starts from the recent window."""
    w = es[ES_WORK : ES_WORK + 18]
    for i in range(3):
        es[ES_OTHETA + i] = es[ES_THETA + i]
        es[ES_CTHETA + i] = es[ES_THETA + i]
        es[ES_CSZY + i] = es[ES_WSZY + i]
    for i in range(9):
        es[ES_CSZP + i] = es[ES_WSZP + i]
        es[ES_CSZZ + i] = es[ES_WSZZ + i]
    es[ES_CNW] = es[ES_WNW]
    es[ES_FROZEN] = 1.0
    scale = es[ES_SIGMA2] * es[ES_LRV]
    if not _sandwich(es[ES_SZP : ES_SZP + 9], es[ES_SZZ : ES_SZZ + 9], rc[eq + 3 : eq + 6], rc[eq + 6 : eq + 9],
                     scale, w[0:9], w[9:18], es[ES_OCOV : ES_OCOV + 9]):
        for i in range(9):
            es[ES_OCOV + i] = 0.0


@kernel
def _candidate_wald(es: np.ndarray, rc: np.ndarray, eq: int) -> float:
    """Candidate theta (data since the alarm, weak prior at the old estimate) and its Wald statistic.

    W = d' (P_cand + P_old)^-1 d, d = theta_cand - theta_old: chi-square(3) if the payload did not change.
    """
    w = es[ES_WORK : ES_WORK + 27]
    lam = rc[eq + 3 : eq + 6]
    if not _solve_sums(es[ES_CSZP : ES_CSZP + 9], es[ES_CSZY : ES_CSZY + 3], lam, es[ES_OTHETA : ES_OTHETA + 3],
                       w[0:9], w[9:18], es[ES_CTHETA : ES_CTHETA + 3]):
        return 0.0
    scale = es[ES_SIGMA2] * es[ES_LRV]
    # Prior variance of the candidate: its prior is the old estimate, as uncertain as that is.
    # The prior's share (its wide spread) keeps P_cand large, and W small, until the data speak.
    if not _sandwich(es[ES_CSZP : ES_CSZP + 9], es[ES_CSZZ : ES_CSZZ + 9], lam, rc[eq + 6 : eq + 9], scale,
                     w[0:9], w[9:18],
                     es[ES_CCOV : ES_CCOV + 9]):
        return 0.0
    s = w[0:9]
    for i in range(9):
        s[i] = es[ES_CCOV + i] + es[ES_OCOV + i]
    if inv3(s, w[9:18]) == 0.0:
        return 0.0
    d0 = es[ES_CTHETA] - es[ES_OTHETA]
    d1 = es[ES_CTHETA + 1] - es[ES_OTHETA + 1]
    d2 = es[ES_CTHETA + 2] - es[ES_OTHETA + 2]
    si = w[9:18]
    return (d0 * (si[0] * d0 + si[1] * d1 + si[2] * d2) + d1 * (si[3] * d0 + si[4] * d1 + si[5] * d2)
            + d2 * (si[6] * d0 + si[7] * d1 + si[8] * d2))


@kernel
def _discount(es: np.ndarray, kappa: float) -> None:
    """Accepted change: the candidate's data (since the alarm) replace the old; `kappa` of the old is kept."""
    for i in range(9):
        es[ES_SZP + i] = kappa * es[ES_SZP + i] + es[ES_CSZP + i]
        es[ES_SZZ + i] = kappa * kappa * es[ES_SZZ + i] + es[ES_CSZZ + i]
        es[ES_H + i] = 0.0
    for i in range(3):
        es[ES_SZY + i] = kappa * es[ES_SZY + i] + es[ES_CSZY + i]
        es[ES_G + i] = 0.0
        es[ES_THETA + i] = es[ES_CTHETA + i]
    es[ES_NW] = kappa * es[ES_NW] + es[ES_CNW]


@kernel
def _open_block(bs: np.ndarray, v: float, w: float, v_ref: float, w_ref: float) -> None:
    """Start a block at this sample: empty integrals, the start values of the differenced signals."""
    for i in range(BS_ACC_PV, BS_ACC_ZW + 2):
        bs[i] = 0.0
    bs[BS_COUNT] = 0.0
    bs[BS_SPAN] = 0.0
    bs[BS_START], bs[BS_START + 1], bs[BS_START + 2], bs[BS_START + 3] = v, w, v_ref, w_ref


@kernel
def _commit(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray) -> None:
    """The candidate replaces the old estimate (a detected change)."""
    _discount(esv, rc[RC_DISCOUNT])
    _discount(esw, rc[RC_DISCOUNT])
    _solve(esv, rc, RC_EQ_V)
    _solve(esw, rc, RC_EQ_W)
    bs[BS_CHANGES] += 1.0
    bs[BS_HOLDOFF] = rc[RC_HOLDOFF]


@cold_kernel  # once per block, and large: a call of its own keeps the 1 kHz loop small
def _change_test(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray, stat: float) -> None:
    """Alarm, candidate and decision: a detected change never throws the estimate back to the prior.

    An alarm (score statistic over its threshold for CD_PERSIST_BLOCKS blocks) keeps the current
    estimate as the old hypothesis and starts a candidate from the recent window's data; the old
    estimate keeps learning from every block. While the candidate's Wald statistic against the old
    estimate stays over RC_ACCEPT (for RC_ACCEPT_BLOCKS blocks) the candidate is the output
    (BS_USE). It replaces the old estimate for good (a change, BS_CHANGES) when the statistic
    passes RC_COMMIT, or once it has been the output for RC_COMMIT_BLOCKS blocks in a row, or at the
    end of its life (RC_CAND_MAX blocks) if it is the output then; otherwise it is dropped and
    nothing was lost.
    """
    bs[BS_STAT] = stat
    bs[BS_NBLOCKS] += 1.0
    if bs[BS_CAND] > 0.0:
        bs[BS_CAND] += 1.0
        wald = _candidate_wald(esv, rc, RC_EQ_V) + _candidate_wald(esw, rc, RC_EQ_W)
        bs[BS_WALD] = wald
        if wald > rc[RC_ACCEPT]:
            bs[BS_WALD_OVER] += 1.0
        else:
            bs[BS_WALD_OVER] = 0.0
            bs[BS_USE] = 0.0
        if bs[BS_WALD_OVER] >= rc[RC_ACCEPT_BLOCKS]:
            bs[BS_USE] = 1.0
        end = bs[BS_CAND] > rc[RC_CAND_MAX]
        held = bs[BS_WALD_OVER] >= rc[RC_ACCEPT_BLOCKS] + rc[RC_COMMIT_BLOCKS]
        if bs[BS_USE] > 0.0 and (wald > rc[RC_COMMIT] or held or end):
            _commit(bs, esv, esw, rc)
            end = True
        if end:
            esv[ES_FROZEN] = 0.0
            esw[ES_FROZEN] = 0.0
            bs[BS_CAND] = 0.0
            bs[BS_USE] = 0.0
            bs[BS_WALD] = 0.0
            bs[BS_WALD_OVER] = 0.0
            bs[BS_OVER] = 0.0
        return
    if bs[BS_HOLDOFF] > 0.0:
        bs[BS_HOLDOFF] -= 1.0
    elif rc[RC_CD_THR] > 0.0 and stat > rc[RC_CD_THR]:
        bs[BS_OVER] += 1.0
    else:
        bs[BS_OVER] = 0.0
    if bs[BS_OVER] >= CD_PERSIST_BLOCKS:
        bs[BS_OVER] = 0.0
        bs[BS_ALARMS] += 1.0
        bs[BS_CAND] = 1.0
        _start_candidate(esv, rc, RC_EQ_V)
        _start_candidate(esw, rc, RC_EQ_W)


def output(block_rows: np.ndarray, esv_rows: np.ndarray, esw_rows: np.ndarray, rc: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """theta_v, theta_w (n, 3) and their covariances (n, 9) of the better-supported hypothesis per row.

    The old estimate, or the candidate while its Wald statistic holds (BS_USE).
    """
    use = np.atleast_2d(block_rows)[:, BS_USE] > 0.0
    out = []
    for rows, eq in ((np.atleast_2d(esv_rows), RC_EQ_V), (np.atleast_2d(esw_rows), RC_EQ_W)):
        theta = np.where(use[:, None], rows[:, ES_CTHETA : ES_CTHETA + 3], rows[:, ES_THETA : ES_THETA + 3])
        cov = np.where(use[:, None], rows[:, ES_CCOV : ES_CCOV + 9], covariance(rows, rc, eq))
        out.extend((theta, cov))
    return out[0], out[2], out[1], out[3]


@kernel
def robust_update(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray, dt: float,
                  v: float, w: float, tau_sum: float, tau_diff: float, v_ref: float, w_ref: float,
                  tau_mean: bool) -> bool:
    """One sample, `dt` seconds after the previous one (by the stamps), of measured (v, w, torques) and
    commanded (v_ref, w_ref); False (nothing changed) for non-finite input or dt <= 0.

    Every signal is integrated over the block by the trapezoid rule on the samples' own times
    (int f dt ~ sum 0.5 dt_i (f_i-1 + f_i)); with `tau_mean` the torques are already the means over
    the interval since the previous sample (formed from the applied voltage) and are integrated as
    tau dt. The block's equations use the integrals divided by its span; a block closes at the first
    sample whose span is within half an interval of `block_s`, so any rate and irregular stamps work.
    """
    if not math.isfinite(v + w + tau_sum + tau_diff + v_ref + w_ref):  # NaN or inf anywhere (one test)
        return False
    x_vw, x_ref = v * w, v_ref * w_ref
    w2, wr2 = w * w, w_ref * w_ref
    if bs[BS_HAVE] == 0.0:
        bs[BS_HAVE] = 1.0
        _open_block(bs, v, w, v_ref, w_ref)
    else:
        if not (dt > 0.0 and math.isfinite(dt)):
            return False
        pv, pw, pts, ptd = bs[BS_PREV], bs[BS_PREV + 1], bs[BS_PREV + 2], bs[BS_PREV + 3]
        pvr, pwr = bs[BS_PREV_REF], bs[BS_PREV_REF + 1]
        a = 0.5 * dt
        bs[BS_ACC_PV] += a * (pv + v)
        bs[BS_ACC_PV + 1] -= a * (pw * pw + w2)
        bs[BS_ACC_PW] += a * (pw + w)
        bs[BS_ACC_PW + 1] += a * (pv * pw + x_vw)
        if tau_mean:
            bs[BS_ACC_PV + 2] += dt * tau_sum
            bs[BS_ACC_PW + 2] += dt * tau_diff
            pts, ptd = tau_sum, tau_diff  # the interval's torque drives this prediction
        else:
            bs[BS_ACC_PV + 2] += a * (pts + tau_sum)
            bs[BS_ACC_PW + 2] += a * (ptd + tau_diff)
        bs[BS_ACC_ZV] += a * (pvr + v_ref)
        bs[BS_ACC_ZV + 1] -= a * (pwr * pwr + wr2)
        bs[BS_ACC_ZW] += a * (pwr + w_ref)
        bs[BS_ACC_ZW + 1] += a * (pvr * pwr + x_ref)
        bs[BS_COUNT] += 1.0
        bs[BS_SPAN] += dt
        span = bs[BS_SPAN]
        if span >= rc[RC_BLOCK_S] - 0.5 * dt:
            # One-step prediction errors of this sample with the current parameters (eq. 23 in this
            # model's terms), once per block: they are published at the block rate.
            tv0, tv1, tv2 = esv[ES_THETA], esv[ES_THETA + 1], esv[ES_THETA + 2]
            tw0, tw1, tw2 = esw[ES_THETA], esw[ES_THETA + 1], esw[ES_THETA + 2]
            bs[BS_E_V] = v - (pv + dt * (tv0 * pv - tv1 * pw * pw + tv2 * pts))
            bs[BS_E_W] = w - (pw + dt * (tw0 * pw + tw1 * pv * pw + tw2 * ptd))
            inv = 1.0 / span
            stat_v = _equation_block(
                esv, rc, RC_EQ_V, rc[RC_FLOOR_V], (v - bs[BS_START]) * inv,
                bs[BS_ACC_PV] * inv, bs[BS_ACC_PV + 1] * inv, bs[BS_ACC_PV + 2] * inv,
                bs[BS_ACC_ZV] * inv, bs[BS_ACC_ZV + 1] * inv, (v_ref - bs[BS_START + 2]) * inv,
            )
            stat_w = _equation_block(
                esw, rc, RC_EQ_W, rc[RC_FLOOR_W], (w - bs[BS_START + 1]) * inv,
                bs[BS_ACC_PW] * inv, bs[BS_ACC_PW + 1] * inv, bs[BS_ACC_PW + 2] * inv,
                bs[BS_ACC_ZW] * inv, bs[BS_ACC_ZW + 1] * inv, (w_ref - bs[BS_START + 3]) * inv,
            )
            _change_test(bs, esv, esw, rc, max(stat_v, stat_w))
            _open_block(bs, v, w, v_ref, w_ref)
    bs[BS_PREV], bs[BS_PREV + 1], bs[BS_PREV + 2], bs[BS_PREV + 3] = v, w, tau_sum, tau_diff
    bs[BS_PREV_REF], bs[BS_PREV_REF + 1] = v_ref, w_ref
    return True
