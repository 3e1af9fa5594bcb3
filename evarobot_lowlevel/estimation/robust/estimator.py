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
instead of winding up. At the start the yaw equation's J_eff and friction get extra prior weight that
fades over `early_prior_s` (`fade_early_prior`): the first seconds barely separate J_eff from c_j.

Noise: the residuals' level (sigma^2, from sums with residuals clipped at CLIP_SIGMAS) and colour
(long-run variance factor, Newey-West over NW_LAGS lags) at the current theta (`noise`) are estimated
online, so a rougher floor
raises the variances instead of an alarm. Covariances (`covariance`) are the IV sandwich scaled by
both, plus the prior's share at the pull the data show (`sums.pulled_prior_var`).

Payload changes: a score test on the recent window (scaled by the same noise level and colour)
raises an alarm; the current estimate is kept as the old hypothesis and a candidate is estimated
from the data since the most likely change time (`relocate`). The candidate becomes the
output only while its Wald statistic against the old estimate holds, and replaces the old data only
when it is clearly better supported (`change`); an alarm that was not a change costs nothing,
and the output never falls back to the prior. A change too small for the score test widens the
interval (the drift check, `drift`) and, once the recent data disagree clearly, starts a
candidate too (the drift alarm).

Over 300 lines: the update's steps, and the table of `output_row`'s scratch with its constants.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import inline_kernel, kernel
from evarobot_lowlevel.estimation.linalg import inv3
from evarobot_lowlevel.estimation.robust.change import change_test
from evarobot_lowlevel.estimation.robust.drift import DRIFT_ROW_WORK, drift_row
from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK
from evarobot_lowlevel.estimation.robust.layout import (BS_ACC_PV, BS_ACC_PW, BS_ACC_ZV, BS_ACC_ZW, BS_COUNT, BS_E_V,
                                                        BS_E_W, BS_HAVE, BS_PREV, BS_PREV_REF, BS_SIZE, BS_SPAN,
                                                        BS_START, BS_USE, CD_RIDGE, EQ_PRIOR_VAR, EQ_THETA0, ES_CCOV,
                                                        ES_CNW, ES_CSZP, ES_CSZY, ES_CSZZ, ES_CTHETA, ES_DNW, ES_DSZP,
                                                        ES_DSZY, ES_DSZZ, ES_FROZEN, ES_G, ES_H, ES_LRV, ES_NW,
                                                        ES_PREV_DX, ES_SIGMA2, ES_SNAP, ES_STAT, ES_SZP, ES_SZY,
                                                        ES_SZZ, ES_THETA, ES_WNW, ES_WORK_A, ES_WORK_HINV, ES_WSZP,
                                                        ES_WSZY, ES_WSZZ, RC_BLOCK_S, RC_CD_GAMMA, RC_CURVATURE,
                                                        RC_DRIFT_GAMMA, RC_EFFORT_LEAD, RC_EQ_V, RC_EQ_W, RC_FLOOR_V,
                                                        RC_FLOOR_W, RC_GAMMA, RC_NOISE_START_BLOCKS, RC_SEED_GAMMA,
                                                        RC_VOLTAGE_LAG)
from evarobot_lowlevel.estimation.robust.hac import add_lags
from evarobot_lowlevel.estimation.robust.noise import add_noise_row, push_noise_ring
from evarobot_lowlevel.estimation.robust.relocate import push_ring
from evarobot_lowlevel.estimation.robust.sums import (COVARIANCE_SCRATCH, CW_A, CW_AINV, CW_GMM, CW_SIZE, _solve,
                                                      estimate_covariance, fade_early_prior, fade_seed)
from evarobot_lowlevel.estimation.robust.window import add_block_sums, push_checkpoint
from evarobot_lowlevel.state_layouts import Layout


@kernel
def _covariance_rows(rows: np.ndarray, prior_var: np.ndarray, theta0: np.ndarray, out: np.ndarray,
                     published: bool) -> None:
    """Fill `out` (n, 9) with the covariance of each equation-state row (see `covariance`)."""
    a = np.empty(9)
    ainv = np.empty(9)
    g = np.empty(GMM_WORK)
    for n in range(rows.shape[0]):
        if not estimate_covariance(rows[n], prior_var, theta0, a, ainv, g, out[n], published):
            out[n, :] = np.nan


def covariance(eq_rows: np.ndarray, rc: np.ndarray, eq: int, published: bool = True) -> np.ndarray:
    """Covariance rows (n, 9) of theta from equation-state rows (n, ES_SNAP or more): IV sandwich + prior share.

    cov = sigma^2 lrv A^-1 S_zz A^-T + A^-1 Lambda Sigma Lambda A^-T,  A = S_zphi + Lambda (the row's ES_LAM),
    with sigma^2, lrv the published ones (ES_SIGMA2_OUT, ES_LRV_OUT: `noise`) and Sigma the prior's pull the
    data show (`sums.pulled_prior_var`, at most Sigma_0); after a change that carried information (ES_GMM)
    the inverse of the GMM normal matrix (`gmm`). `published` False: with the tests' sigma^2 and lrv
    (ES_SIGMA2, ES_LRV) and Sigma_0, as the change time and the window check take it.
    """
    rows = np.ascontiguousarray(np.atleast_2d(eq_rows), dtype=np.float64)
    out = np.empty((rows.shape[0], 9))
    _covariance_rows(rows, np.ascontiguousarray(rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3]),
                     np.ascontiguousarray(rc[eq + EQ_THETA0 : eq + EQ_THETA0 + 3]), out, published)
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
    hinv = es[ES_WORK_HINV : ES_WORK_HINV + 9]
    # Within one window the instruments can be nearly collinear (v_ref barely moves, so w_ref and
    # v_ref*w_ref align); a ridge of 10 % of the diagonal keeps H^-1 from amplifying model error.
    hreg = es[ES_WORK_A : ES_WORK_A + 9]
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
    gamma, sg, dg = rc[RC_GAMMA], rc[RC_SEED_GAMMA], rc[RC_DRIFT_GAMMA]
    for i in range(3):
        es[ES_SZY + i] = gamma * es[ES_SZY + i] + z[i] * y
        es[ES_WSZY + i] = sg * es[ES_WSZY + i] + z[i] * y
        es[ES_DSZY + i] = dg * es[ES_DSZY + i] + z[i] * y
        es[ES_CSZY + i] += z[i] * y
        for j in range(3):
            zp, zz = z[i] * p[j], z[i] * z[j]
            es[ES_SZP + 3 * i + j] = gamma * es[ES_SZP + 3 * i + j] + zp
            es[ES_SZZ + 3 * i + j] = gamma * gamma * es[ES_SZZ + 3 * i + j] + zz
            es[ES_WSZP + 3 * i + j] = sg * es[ES_WSZP + 3 * i + j] + zp
            es[ES_WSZZ + 3 * i + j] = sg * sg * es[ES_WSZZ + 3 * i + j] + zz
            es[ES_DSZP + 3 * i + j] = dg * es[ES_DSZP + 3 * i + j] + zp
            es[ES_DSZZ + 3 * i + j] = dg * dg * es[ES_DSZZ + 3 * i + j] + zz
            es[ES_CSZP + 3 * i + j] += zp
            es[ES_CSZZ + 3 * i + j] += zz
    es[ES_NW] = gamma * es[ES_NW] + 1.0
    es[ES_WNW] = sg * es[ES_WNW] + 1.0
    es[ES_DNW] = dg * es[ES_DNW] + 1.0
    es[ES_CNW] += 1.0
    add_block_sums(es, y, p, z)
    add_lags(es, gamma, z0, z1, z2)
    push_ring(es)
    fade_seed(es, rc, gamma)
    fade_early_prior(es, rc, eq)
    _solve(es, rc, eq)
    push_checkpoint(es, rc, eq)
    e_post = y - (p0 * th[0] + p1 * th[1] + p2 * th[2])
    if es[ES_FROZEN] == 0.0:  # a change's misfit is neither noise level nor colour
        add_noise_row(es, gamma, rc[RC_NOISE_START_BLOCKS], y, p0, p1, p2, e_post)
    push_noise_ring(es)  # beside `relocate`'s ring entry of this block, if it made one
    return stat


@kernel
def _open_block(bs: np.ndarray, v: float, w: float, v_ref: float, w_ref: float) -> None:
    """Start a block at this sample: empty integrals, the start values of the differenced signals."""
    for i in range(BS_ACC_PV, BS_ACC_ZW + 2):
        bs[i] = 0.0
    bs[BS_COUNT] = 0.0
    bs[BS_SPAN] = 0.0
    bs[BS_START], bs[BS_START + 1], bs[BS_START + 2], bs[BS_START + 3] = v, w, v_ref, w_ref


# Scratch of `output_row`.
OUTPUT_SCRATCH = Layout('OW_', (
    ('OW_COVARIANCE', COVARIANCE_SCRATCH.size, 'scratch of `sums.estimate_covariance` (CW_*)'),
    ('OW_DRIFT', DRIFT_ROW_WORK, 'scratch of `drift.drift_row` (DR_*)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
OW_COVARIANCE = 0  # 60 slots: scratch of `sums.estimate_covariance` (CW_*)
OW_DRIFT = 60  # 87 slots: scratch of `drift.drift_row` (DR_*)
OW_SIZE = 147
# --- end of generated ---
OUTPUT_WORK = OW_SIZE  # scratch floats of `output_row`


@kernel
def output_row(use: bool, es: np.ndarray, rc: np.ndarray, eq: int, theta: np.ndarray, cov: np.ndarray,
               work: np.ndarray) -> float:
    """One equation of one state row as `output` has it: theta (3), cov (9); returns the drift share pi.

    The candidate while it is the output (`use`, BS_USE); otherwise the estimate, its covariance widened
    by the drift check (`drift.drift_row`; NaN if singular). `work`: OUTPUT_WORK floats of scratch.
    """
    if use:
        for i in range(3):
            theta[i] = es[ES_CTHETA + i]
        for i in range(9):
            cov[i] = es[ES_CCOV + i]
        return 0.0
    for i in range(3):
        theta[i] = es[ES_THETA + i]
    cw = work[OW_COVARIANCE : OW_COVARIANCE + CW_SIZE]
    if not estimate_covariance(es, rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3],
                               rc[eq + EQ_THETA0 : eq + EQ_THETA0 + 3], cw[CW_A : CW_A + 9],
                               cw[CW_AINV : CW_AINV + 9], cw[CW_GMM : CW_SIZE], cov, True):
        for i in range(9):
            cov[i] = np.nan
        return 0.0
    return drift_row(es, rc, eq, theta, cov, work[OW_DRIFT : OW_SIZE])


@kernel
def _output_rows(snaps: np.ndarray, rc: np.ndarray, theta_v: np.ndarray, theta_w: np.ndarray, cov_v: np.ndarray,
                 cov_w: np.ndarray, share: np.ndarray) -> None:
    """`output_row` of both equations for every snapshot row (block state, then the v and w rows)."""
    work = np.empty(OUTPUT_WORK)
    v0, w0 = BS_SIZE, BS_SIZE + ES_SNAP
    for n in range(snaps.shape[0]):
        row = snaps[n]
        use = row[BS_USE] > 0.0
        share[n, 0] = output_row(use, row[v0 : v0 + ES_SNAP], rc, RC_EQ_V, theta_v[n], cov_v[n], work)
        share[n, 1] = output_row(use, row[w0 : w0 + ES_SNAP], rc, RC_EQ_W, theta_w[n], cov_w[n], work)


def output(snaps: np.ndarray, rc: np.ndarray,
           share: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """theta_v, theta_w (n, 3) and their covariances (n, 9) of the better-supported hypothesis per snapshot row.

    `snaps`: rows of the block state, then the v- and w-equation rows up to ES_SNAP (`snapshot`). The old
    estimate, or the candidate while its Wald statistic holds (BS_USE); the old estimate's covariance
    widened as far as the recent data disagree with it (`drift`). Row by row as `output_row`, which the
    offline simulator's feed to the controller uses. `share` (n, 2), if given, receives each row's drift
    share pi of the v- and w-equation (0: the interval is the estimate's own).
    """
    rows = np.ascontiguousarray(np.atleast_2d(snaps), dtype=np.float64)  # no copy of a C-ordered log
    n = rows.shape[0]
    theta_v, theta_w, cov_v, cov_w = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 9)), np.empty((n, 9))
    pi = np.empty((n, 2))
    _output_rows(rows, np.ascontiguousarray(rc, dtype=np.float64), theta_v, theta_w, cov_v, cov_w, pi)
    if share is not None:
        share[:] = pi
    return theta_v, theta_w, cov_v, cov_w


@inline_kernel
def _curvature_step(es: np.ndarray, c: float, dx0: float, dx1: float, dx2: float, torque: bool) -> tuple:
    """One equation's share of `_curvature_correction`: c (dx - dx_prev) for its three regressors' changes dx
    over this interval (ES_PREV_DX keeps the previous interval's); the torque's only when `torque`."""
    p0, p1, p2 = es[ES_PREV_DX], es[ES_PREV_DX + 1], es[ES_PREV_DX + 2]
    es[ES_PREV_DX], es[ES_PREV_DX + 1], es[ES_PREV_DX + 2] = dx0, dx1, dx2
    return c * (dx0 - p0), c * (dx1 - p1), (c * (dx2 - p2) if torque else 0.0)


@inline_kernel
def _curvature_correction(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, dt: float, v: float, w: float,
                          tau_sum: float, tau_diff: float, tau_mean: bool) -> None:
    """The trapezoid rule's end correction of the block integrals, one interval's share.

    Euler-Maclaurin: int f dt = trapezoid - (h^2 / 12) (f'(end) - f'(start)) + O(h^4). With f' from the samples'
    backward differences, each interval adds -(dt / 12) ((f_k - f_k-1) - (f_k-1 - f_k-2)), which sums over the
    block to that term. The rule alone shrinks a signal of frequency f by (2 pi f h)^2 / 12: the excitation's
    2-4 Hz at 100 Hz samples by 0.3 %, in the regressors and not in the velocity change they explain. Torques
    formed from the voltage are interval means, integrated exactly, and take no correction.
    """
    pv, pw, pts, ptd = bs[BS_PREV], bs[BS_PREV + 1], bs[BS_PREV + 2], bs[BS_PREV + 3]
    c = -dt / 12.0
    a0, a1, a2 = _curvature_step(esv, c, v - pv, w * w - pw * pw, tau_sum - pts, not tau_mean)
    bs[BS_ACC_PV] += a0
    bs[BS_ACC_PV + 1] -= a1
    bs[BS_ACC_PV + 2] += a2
    b0, b1, b2 = _curvature_step(esw, c, w - pw, v * w - pv * pw, tau_diff - ptd, not tau_mean)
    bs[BS_ACC_PW] += b0
    bs[BS_ACC_PW + 1] += b1
    bs[BS_ACC_PW + 2] += b2


@inline_kernel  # inlined: the loop's contracted arithmetic reaches across the call (_jit.inline_kernel)
def robust_update(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray, dt: float,
                  v: float, w: float, tau_sum: float, tau_diff: float, v_ref: float, w_ref: float,
                  tau_mean: bool) -> bool:
    """One sample, `dt` seconds after the previous one (by the stamps), of measured (v, w, torques) and
    commanded (v_ref, w_ref); False (nothing changed) for non-finite input or dt <= 0.

    Every signal is integrated over the block by the trapezoid rule on the samples' own times
    (int f dt ~ sum 0.5 dt_i (f_i-1 + f_i)); with `tau_mean` the torques are already the means over
    the interval since the previous sample (formed from the applied voltage) and are integrated as
    tau dt less the current's lag behind them (RC_VOLTAGE_LAG, L / R, times the change of tau). With
    RC_CURVATURE the sampled signals' integrals take the rule's end correction (`_curvature_correction`).
    The block's equations use the integrals divided by its span; a block closes at the first sample whose
    span is within half an interval of `block_s`, so any rate and irregular stamps work.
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
            # Eq. (1) over the interval: int i dt = dt (E - eta K_b w) / R - (L / R) (i_k - i_k-1), the change of
            # the current taken as the change of the formed torque (the current lags it by L / R).
            lag = rc[RC_VOLTAGE_LAG]
            bs[BS_ACC_PV + 2] += dt * tau_sum - lag * (tau_sum - pts)
            bs[BS_ACC_PW + 2] += dt * tau_diff - lag * (tau_diff - ptd)
            pts, ptd = tau_sum, tau_diff  # the interval's torque drives this prediction
        else:
            # Trapezoid rule; with a lead the integral of tau(t + lead): + lead (tau_k - tau_k-1) per interval.
            lead = rc[RC_EFFORT_LEAD]
            bs[BS_ACC_PV + 2] += a * (pts + tau_sum) + lead * (tau_sum - pts)
            bs[BS_ACC_PW + 2] += a * (ptd + tau_diff) + lead * (tau_diff - ptd)
        bs[BS_ACC_ZV] += a * (pvr + v_ref)
        bs[BS_ACC_ZV + 1] -= a * (pwr * pwr + wr2)
        bs[BS_ACC_ZW] += a * (pwr + w_ref)
        bs[BS_ACC_ZW + 1] += a * (pvr * pwr + x_ref)
        if rc[RC_CURVATURE] != 0.0:
            _curvature_correction(bs, esv, esw, dt, v, w, tau_sum, tau_diff, tau_mean)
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
            change_test(bs, esv, esw, rc, max(stat_v, stat_w))
            _open_block(bs, v, w, v_ref, w_ref)
    bs[BS_PREV], bs[BS_PREV + 1], bs[BS_PREV + 2], bs[BS_PREV + 3] = v, w, tau_sum, tau_diff
    bs[BS_PREV_REF], bs[BS_PREV_REF + 1] = v_ref, w_ref
    return True
