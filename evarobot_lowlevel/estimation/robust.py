"""Robust estimator: block-summed instrumental variables with regularised forgetting and change test.

Closed-loop identification (NOTES.md): the PI answers the unmeasured disturbance torque, so the
measured torque correlates with the equation error and least squares is biased. Here each equation
of (24) is summed over blocks of `block_s` (so the held disturbance leaves nearly white block errors)
and solved by instrumental variables built from the commanded reference, which the disturbance does
not touch:

    v-equation:  dv/dt = c_v v + c_d (-w^2) + c_m (tau_r + tau_l)       instruments v_ref, -w_ref^2, dv_ref/dt
    w-equation:  dw/dt = c_w w + c_j (v w)  + c_t (tau_r - tau_l)       instruments w_ref, v_ref w_ref, dw_ref/dt

with c_m = 1/(r m_eff), c_d = m d / m_eff, c_t = L/(2 r J_eff), c_j = m d / J_eff (eq. 24). The
nominal robot is a weak prior that is never forgotten, so unexcited directions fall back to it
instead of winding up; a score test on the innovations detects a payload change and discounts the
old data. Covariances (`covariance`) are the IV sandwich, inflated by the residuals' lag-1
correlation, plus the prior's share.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.linalg import inv3

# Block state.
BS_COUNT, BS_HAVE, BS_PREV, BS_PREV_REF, BS_START = 0, 1, 2, 6, 8  # PREV: v, w, tau_sum, tau_diff; REF: v, w
BS_ACC_PV, BS_ACC_PW, BS_ACC_ZV, BS_ACC_ZW = 12, 15, 18, 20  # time integrals over the block (s x signal)
BS_E_V, BS_E_W, BS_NBLOCKS, BS_HOLDOFF, BS_CHANGES, BS_STAT = 22, 23, 24, 25, 26, 27
BS_OVER = 28  # consecutive blocks with the change statistic over its threshold
BS_SPAN = 29  # length of the open block (s), from the samples' stamps
BS_SIZE = 30

# Per-equation state.
ES_SZP, ES_SZY, ES_SZZ, ES_THETA = 0, 9, 12, 21
ES_SSE, ES_NW, ES_C1, ES_EPREV = 24, 25, 26, 27
ES_G, ES_H, ES_STAT, ES_SIGMA2, ES_RHO = 28, 31, 40, 41, 42
ES_WORK = 43  # scratch: 3x3 A, A^-1, H^-1 and a 3-vector
ES_SIZE = ES_WORK + 3 * 9 + 3

# Configuration.
RC_B, RC_H, RC_GAMMA, RC_CD_GAMMA, RC_CD_THR, RC_DISCOUNT, RC_HOLDOFF = range(7)
RC_EQ_V, RC_EQ_W = 7, 16  # each: theta0 (3), lambda diag (3), prior variance (3)
RC_FLOOR_V, RC_FLOOR_W = 25, 26  # residual variance floors of the change test
RC_BLOCK_S = 27  # block length (s): a block closes at the first sample within half an interval of it
RC_SIZE = 28
CD_RIDGE = 0.1  # relative ridge on the change test's window information
CD_PERSIST_BLOCKS = 10  # blocks in a row over the threshold before a change is declared


@kernel
def _long_run(rho: float) -> float:
    """Long-run variance factor of residuals with lag-1 correlation rho (AR(1): (1 + rho)/(1 - rho))."""
    return (1.0 + rho) / (1.0 - rho)


@kernel
def _solve(es: np.ndarray, rc: np.ndarray, eq: int) -> None:
    """theta = (S_zphi + Lambda)^-1 (S_zy + Lambda theta0); residual variance and lag-1 correlation.

    The covariance is not needed on the 1 kHz path: `covariance` computes it from a state row.
    """
    a = es[ES_WORK : ES_WORK + 9]
    ainv = es[ES_WORK + 9 : ES_WORK + 18]
    theta = es[ES_WORK + 27 : ES_WORK + 30]
    for i in range(9):
        a[i] = es[ES_SZP + i]
    for i in range(3):
        a[4 * i] += rc[eq + 3 + i]
    if inv3(a, ainv) == 0.0:
        return
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += ainv[3 * i + j] * (es[ES_SZY + j] + rc[eq + 3 + j] * rc[eq + j])
        theta[i] = acc
    for i in range(3):
        if not math.isfinite(theta[i]):
            return
    for i in range(3):
        es[ES_THETA + i] = theta[i]
    dof = es[ES_NW] - 3.0
    es[ES_SIGMA2] = es[ES_SSE] / dof if dof > 1.0 else 0.0
    rho = es[ES_C1] / es[ES_SSE] if es[ES_SSE] > 0.0 else 0.0
    es[ES_RHO] = min(max(rho, 0.0), 0.95)


@kernel
def _covariance_rows(rows: np.ndarray, lam: np.ndarray, prior_var: np.ndarray, out: np.ndarray) -> None:
    """Fill `out` (n, 9) with the covariance of each equation-state row (see `covariance`)."""
    a = np.empty(9)
    ainv = np.empty(9)
    for n in range(rows.shape[0]):
        row = rows[n]
        for i in range(9):
            a[i] = row[ES_SZP + i]
        for i in range(3):
            a[4 * i] += lam[i]
        if inv3(a, ainv) == 0.0:
            out[n, :] = np.nan
            continue
        scale = row[ES_SIGMA2] * _long_run(row[ES_RHO])
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for p in range(3):
                    for q in range(3):
                        acc += ainv[3 * i + p] * row[ES_SZZ + 3 * p + q] * ainv[3 * j + q]
                prior = 0.0
                for p in range(3):
                    prior += ainv[3 * i + p] * lam[p] * lam[p] * prior_var[p] * ainv[3 * j + p]
                out[n, 3 * i + j] = scale * acc + prior


def covariance(eq_rows: np.ndarray, rc: np.ndarray, eq: int) -> np.ndarray:
    """Covariance rows (n, 9) of theta from equation-state rows (n, ES_SIZE): IV sandwich + prior share.

    cov = sigma^2 (1 + 2 rho) A^-1 S_zz A^-T + A^-1 Lambda Sigma_0 Lambda A^-T,  A = S_zphi + Lambda.
    """
    rows = np.ascontiguousarray(np.atleast_2d(eq_rows), dtype=np.float64)
    out = np.empty((rows.shape[0], 9))
    _covariance_rows(rows, np.ascontiguousarray(rc[eq + 3 : eq + 6]), np.ascontiguousarray(rc[eq + 6 : eq + 9]), out)
    return out


@kernel
def _equation_block(es: np.ndarray, rc: np.ndarray, eq: int, floor: float, y: float,
                    p0: float, p1: float, p2: float, z0: float, z1: float, z2: float) -> float:
    """Add one block (output y, regressor p, instrument z); returns the change-test statistic."""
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
    scale = max(es[ES_SIGMA2], floor) * _long_run(es[ES_RHO])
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
    gamma = rc[RC_GAMMA]
    for i in range(3):
        es[ES_SZY + i] = gamma * es[ES_SZY + i] + z[i] * y
        for j in range(3):
            es[ES_SZP + 3 * i + j] = gamma * es[ES_SZP + 3 * i + j] + z[i] * p[j]
            es[ES_SZZ + 3 * i + j] = gamma * gamma * es[ES_SZZ + 3 * i + j] + z[i] * z[j]
    es[ES_NW] = gamma * es[ES_NW] + 1.0
    _solve(es, rc, eq)
    e_post = y - (p0 * th[0] + p1 * th[1] + p2 * th[2])
    es[ES_SSE] = gamma * es[ES_SSE] + e_post * e_post
    es[ES_C1] = gamma * es[ES_C1] + e_post * es[ES_EPREV]
    es[ES_EPREV] = e_post
    return stat


@kernel
def _discount(es: np.ndarray, kappa: float) -> None:
    """Keep only the share `kappa` of the old data (after a detected change)."""
    for i in range(9):
        es[ES_SZP + i] *= kappa
        es[ES_SZZ + i] *= kappa * kappa
        es[ES_H + i] = 0.0
    for i in range(3):
        es[ES_SZY + i] *= kappa
        es[ES_G + i] = 0.0
    es[ES_SSE] *= kappa
    es[ES_C1] *= kappa
    es[ES_NW] *= kappa


@kernel
def _open_block(bs: np.ndarray, v: float, w: float, v_ref: float, w_ref: float) -> None:
    """Start a block at this sample: empty integrals, the start values of the differenced signals."""
    for i in range(BS_ACC_PV, BS_ACC_ZW + 2):
        bs[i] = 0.0
    bs[BS_COUNT] = 0.0
    bs[BS_SPAN] = 0.0
    bs[BS_START], bs[BS_START + 1], bs[BS_START + 2], bs[BS_START + 3] = v, w, v_ref, w_ref


@kernel
def _change_test(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray, stat: float) -> None:
    """Count blocks over the threshold; a change that persists discounts the old data of both equations.

    A real payload change keeps the statistic up for the whole window; brief model error near the
    eight's slow turns does not.
    """
    bs[BS_STAT] = stat
    bs[BS_NBLOCKS] += 1.0
    if bs[BS_HOLDOFF] > 0.0:
        bs[BS_HOLDOFF] -= 1.0
    elif rc[RC_CD_THR] > 0.0 and stat > rc[RC_CD_THR]:
        bs[BS_OVER] += 1.0
    else:
        bs[BS_OVER] = 0.0
    if bs[BS_OVER] >= CD_PERSIST_BLOCKS:
        bs[BS_OVER] = 0.0
        _discount(esv, rc[RC_DISCOUNT])
        _discount(esw, rc[RC_DISCOUNT])
        bs[BS_HOLDOFF] = rc[RC_HOLDOFF]
        bs[BS_CHANGES] += 1.0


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
