"""Solvers of the robust estimator's block sums (see `estimator`; the state layout is `layout`).

The solvers turn the instrumental-variable sums into theta and its sandwich covariance; the noise's
colour is the Newey-West long-run variance factor of the residuals.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.linalg import inv3
from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK, GM_MINV, gmm_solve
from evarobot_lowlevel.estimation.robust.hac import effective_szz
from evarobot_lowlevel.estimation.robust.layout import (EQ_LAMBDA, EQ_PRIOR_VAR, EQ_THETA0, ES_CNW, ES_CSZP, ES_CSZY,
                                                        ES_CSZZ, ES_EARLY, ES_GMM, ES_GWORK, ES_LAGS, ES_LAM, ES_LRV,
                                                        ES_LRV_OUT, ES_NDIFF, ES_NDIFF_W, ES_NNW, ES_NW, ES_OMEGA,
                                                        ES_OMTH, ES_SEED_IN, ES_SIGMA2, ES_SIGMA2_OUT, ES_SNW, ES_SSE,
                                                        ES_SSZP, ES_SSZY, ES_SSZZ, ES_SZP, ES_SZY, ES_SZZ, ES_SZZ_EFF,
                                                        ES_THETA, ES_WORK_A, ES_WORK_AINV, NW_LAGS, RC_EARLY_GAMMA,
                                                        RC_EARLY_V, RC_EARLY_W, RC_EQ_V, RC_FLOOR_V, RC_FLOOR_W,
                                                        RC_SEED_FADE,
                                                        SEED_IN_CANDIDATE, SEED_IN_CANDIDATE_KEPT, SEED_IN_ESTIMATE,
                                                        SEED_IN_NONE, SUMS_SIZE)
from evarobot_lowlevel.state_layouts import Layout

# Scratch of `estimate_covariance`, for callers that pass one array.
COVARIANCE_SCRATCH = Layout('CW_', (
    ('CW_A', 9, '`a`'),
    ('CW_AINV', 9, '`ainv`'),
    ('CW_GMM', GMM_WORK, '`g` (GM_*)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
CW_A = 0  # 9 slots: `a`
CW_AINV = 9  # 9 slots: `ainv`
CW_GMM = 18  # 42 slots: `g` (GM_*)
CW_SIZE = 60
# --- end of generated ---


@kernel
def _long_run(es: np.ndarray, published: bool) -> float:
    """Long-run variance factor of the residuals (Newey-West, Bartlett weights over NW_LAGS lags).

    lrv = 1 + 2 sum_k (1 - k/(K+1)) r_k, r_k = sum e_t e_{t-k} / sum e_t^2: the variance of a sum of
    n correlated residuals is n sigma^2 lrv. Bounded to [0.5, K + 1]. `published`: of the sums with the
    start at the theta of its end (ES_NDIFF, `noise`), else of the residuals as they came.
    """
    d = 1.0 if published else 0.0
    sse = es[ES_SSE] + d * es[ES_NDIFF]
    if sse <= 0.0:
        return 1.0
    acc = 0.0
    for k in range(NW_LAGS):
        acc += (1.0 - (k + 1.0) / (NW_LAGS + 1.0)) * (es[ES_LAGS + k] + d * es[ES_NDIFF + 1 + k])
    return min(max(1.0 + 2.0 * acc / sse, 0.5), NW_LAGS + 1.0)


@kernel
def early_slot(eq: int) -> int:
    """Where the early prior's weights of equation `eq` (RC_EQ_V or RC_EQ_W) start in rc."""
    return RC_EARLY_V if eq == RC_EQ_V else RC_EARLY_W


@kernel
def fade_early_prior(es: np.ndarray, rc: np.ndarray, eq: int) -> None:
    """One block on: ES_LAM = the nominal prior's weight + what is left of the early prior's extra weight.

    Lambda_i = lambda_i + f lambda_early_i, f = RC_EARLY_GAMMA^blocks (`initial_prior` sets f = 1).
    """
    early = early_slot(eq)
    f = es[ES_EARLY] * rc[RC_EARLY_GAMMA]
    es[ES_EARLY] = f
    for i in range(3):
        es[ES_LAM + i] = rc[eq + EQ_LAMBDA + i] + f * rc[early + i]


def initial_prior(es: np.ndarray, rc: np.ndarray, eq: int) -> None:
    """A fresh equation state: theta at the prior, the early prior at its full weight."""
    early = early_slot(eq)
    es[ES_THETA : ES_THETA + 3] = rc[eq + EQ_THETA0 : eq + EQ_THETA0 + 3]
    es[ES_EARLY] = 1.0
    es[ES_LAM : ES_LAM + 3] = rc[eq + EQ_LAMBDA : eq + EQ_LAMBDA + 3] + rc[early : early + 3]


@kernel
def _regularised_inverse(szp: np.ndarray, lam: np.ndarray, a: np.ndarray, ainv: np.ndarray) -> bool:
    """a = A = S_zphi + Lambda, ainv = A^-1; False if singular."""
    for i in range(9):
        a[i] = szp[i]
    for i in range(3):
        a[4 * i] += lam[i]
    return inv3(a, ainv) != 0.0


@kernel
def _sandwich(szp: np.ndarray, szz: np.ndarray, lam: np.ndarray, prior_var: np.ndarray, scale: float,
              a: np.ndarray, ainv: np.ndarray, out: np.ndarray) -> bool:
    """out = scale A^-1 S_zz A^-T + A^-1 Lambda Sigma_0 Lambda A^-T with A = S_zphi + Lambda; False if singular."""
    if not _regularised_inverse(szp, lam, a, ainv):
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
    if not _regularised_inverse(szp, lam, a, ainv):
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

    After a change that carried information (ES_GMM) theta solves the GMM normal equations of
    `gmm` instead, with the prior Sigma_0 at theta0. The covariance is not needed on the
    1 kHz path: `covariance` computes it from a state row.
    """
    if es[ES_GMM] > 0.0:
        g = es[ES_GWORK : ES_GWORK + GMM_WORK]
        gmm_solve(es[ES_SZP : ES_SZP + 9], es[ES_SZY : ES_SZY + 3], es[ES_SZZ : ES_SZZ + 9], gmm_scale(es, rc, eq),
                  rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3], rc[eq + EQ_THETA0 : eq + EQ_THETA0 + 3],
                  es[ES_OMEGA : ES_OMEGA + 9],
                  es[ES_OMTH : ES_OMTH + 3], g, es[ES_THETA : ES_THETA + 3], g[GM_MINV : GM_MINV + 9])
    else:
        _solve_sums(es[ES_SZP : ES_SZP + 9], es[ES_SZY : ES_SZY + 3], es[ES_LAM : ES_LAM + 3],
                    rc[eq + EQ_THETA0 : eq + EQ_THETA0 + 3], es[ES_WORK_A : ES_WORK_A + 9],
                    es[ES_WORK_AINV : ES_WORK_AINV + 9], es[ES_THETA : ES_THETA + 3])
    dof = es[ES_NNW] - 3.0
    es[ES_SIGMA2] = es[ES_SSE] / dof if dof > 1.0 else 0.0
    es[ES_LRV] = _long_run(es, False)
    if es[ES_NDIFF] == 0.0 and es[ES_NDIFF_W] == 0.0:  # no difference (yet): the same statistics, bit for bit
        es[ES_SIGMA2_OUT] = es[ES_SIGMA2]
        es[ES_LRV_OUT] = es[ES_LRV]
    else:
        dof_out = dof + es[ES_NDIFF_W]
        es[ES_SIGMA2_OUT] = max(es[ES_SSE] + es[ES_NDIFF], 0.0) / dof_out if dof_out > 1.0 else 0.0
        es[ES_LRV_OUT] = _long_run(es, True)
    effective_szz(es)


@kernel
def pulled_prior_var(row: np.ndarray, szz: np.ndarray, prior_var: np.ndarray, theta0: np.ndarray, scale: float,
                     a: np.ndarray, ainv: np.ndarray, out: np.ndarray) -> None:
    """The prior's variance as the published interval states it: the squared pull the data show, at most Sigma_0.

    The prior's share of the covariance is the spread of the prior's bias A^-1 Lambda (theta0 - theta_true).
    With the data's own estimate theta_u = S_zphi^-1 S_zy (no prior) and its variance
    V = scale S_zphi^-1 S_zz S_zphi^-T (`szz` the score's S_zz),
    out_p = min(Sigma_0,p, (theta0_p - theta_u,p)^2 + V_pp): the distance the data put theta0 at, and its
    own uncertainty (about twice it: E (theta0 - theta_u)^2 already holds V once). Sigma_0 (`prior_var`)
    before the data speak: while there is no noise level yet (`scale` 0, so no V),
    where S_zphi is singular, or a value is not finite. `a`, `ainv`: 9 floats of scratch each.
    """
    for i in range(9):
        a[i] = row[ES_SZP + i]
    ok = scale > 0.0 and inv3(a, ainv) != 0.0
    for p in range(3):
        out[p] = prior_var[p]
        if not ok:
            continue
        theta_u = 0.0
        var = 0.0
        for q in range(3):
            theta_u += ainv[3 * p + q] * row[ES_SZY + q]
            for r in range(3):
                var += ainv[3 * p + q] * szz[3 * q + r] * ainv[3 * p + r]
        pull2 = (theta0[p] - theta_u) ** 2 + scale * var
        if math.isfinite(pull2) and pull2 < prior_var[p]:
            out[p] = pull2


@kernel
def estimate_covariance(row: np.ndarray, prior_var: np.ndarray, theta0: np.ndarray, a: np.ndarray, ainv: np.ndarray,
                        g: np.ndarray, out: np.ndarray, published: bool) -> bool:
    """out = covariance of the estimate's theta in an equation-state row (`estimator.covariance`); False if singular.

    `published`: with the published noise statistics (ES_SIGMA2_OUT, ES_LRV_OUT) and the prior's share at the
    pull the data show (`pulled_prior_var`), else with the tests' statistics and Sigma_0 (`prior_var`).
    `theta0`: the prior's mean. `a`, `ainv`: 9 floats of scratch each; `g`: GMM_WORK floats.
    """
    sigma2 = row[ES_SIGMA2_OUT] if published else row[ES_SIGMA2]
    lrv = row[ES_LRV_OUT] if published else row[ES_LRV]
    if row[ES_GMM] > 0.0:  # after a change that carried information: M^-1 of gmm
        floor_scale = max(sigma2, 1e-300) * lrv
        no_theta = ainv[0:3]  # M^-1 does not depend on the prior's mean
        for i in range(3):
            no_theta[i] = 0.0
        if gmm_solve(row[ES_SZP : ES_SZP + 9], row[ES_SZY : ES_SZY + 3], row[ES_SZZ : ES_SZZ + 9], floor_scale,
                     prior_var, no_theta, row[ES_OMEGA : ES_OMEGA + 9], row[ES_OMTH : ES_OMTH + 3], g, a, out):
            return True
    if not published:
        return _sandwich(row[ES_SZP : ES_SZP + 9], row[ES_SZZ : ES_SZZ + 9], row[ES_LAM : ES_LAM + 3], prior_var,
                         sigma2 * lrv, a, ainv, out)
    share_var = g[0:3]
    szz = row[ES_SZZ_EFF : ES_SZZ_EFF + 9]  # the instruments' lags in it (`hac`): lrv S_zz for slow ones
    pulled_prior_var(row, szz, prior_var, theta0, sigma2, a, ainv, share_var)
    return _sandwich(row[ES_SZP : ES_SZP + 9], szz, row[ES_LAM : ES_LAM + 3], share_var, sigma2, a, ainv, out)


@kernel
def gmm_scale(es: np.ndarray, rc: np.ndarray, eq: int) -> float:
    """Data scale s2 = sigma^2 lrv of the GMM normal equations, at least the change test's floor."""
    floor = rc[RC_FLOOR_V] if eq == RC_EQ_V else rc[RC_FLOOR_W]
    return max(es[ES_SIGMA2], floor) * es[ES_LRV]


@kernel
def seed_in_candidate(es: np.ndarray) -> bool:
    """True while the seed sits in the open candidate's sums (fading or kept)."""
    return es[ES_SEED_IN] == SEED_IN_CANDIDATE or es[ES_SEED_IN] == SEED_IN_CANDIDATE_KEPT


@kernel
def fade_seed(es: np.ndarray, rc: np.ndarray, gamma: float) -> None:
    """Take the share 1 - RC_SEED_FADE of what is left of the seed out of the sums that hold it.

    The seed (the recent window at the alarm) starts a candidate off, but part of it is from before the
    change: kept for good, it biases the new estimate by seed weight / all weight of the step, ~10 % of
    a 6 kg change 10 s after it. In the estimate's sums (after a commit) the seed also forgets by
    `gamma` per block, as those sums do. A drift alarm's seed (SEED_IN_CANDIDATE_KEPT: its data are
    mostly after the change, and the candidate needs them to be decided) fades only after a commit.
    """
    where = es[ES_SEED_IN]
    fade = rc[RC_SEED_FADE]
    if where == SEED_IN_NONE or where == SEED_IN_CANDIDATE_KEPT or fade >= 1.0:
        return
    if where == SEED_IN_ESTIMATE:
        for i in range(9):
            es[ES_SSZP + i] *= gamma
            es[ES_SSZZ + i] *= gamma * gamma
        for i in range(3):
            es[ES_SSZY + i] *= gamma
        es[ES_SNW] *= gamma
        p, y, zz, nw = ES_SZP, ES_SZY, ES_SZZ, ES_NW
    else:
        p, y, zz, nw = ES_CSZP, ES_CSZY, ES_CSZZ, ES_CNW
    out = 1.0 - fade
    for i in range(9):
        d = out * es[ES_SSZP + i]
        es[p + i] -= d
        es[ES_SSZP + i] -= d
        d = out * es[ES_SSZZ + i]
        es[zz + i] -= d
        es[ES_SSZZ + i] -= d
    for i in range(3):
        d = out * es[ES_SSZY + i]
        es[y + i] -= d
        es[ES_SSZY + i] -= d
    d = out * es[ES_SNW]
    es[nw] -= d
    es[ES_SNW] -= d
    if es[ES_SNW] < 1e-3:  # under a thousandth of a block: gone
        es[ES_SEED_IN] = SEED_IN_NONE


@kernel
def remove_seed(es: np.ndarray) -> None:
    """Take what is left of a seed out of the estimate's sums at once (a new alarm needs the seed slots)."""
    for i in range(9):
        es[ES_SZP + i] -= es[ES_SSZP + i]
        es[ES_SZZ + i] -= es[ES_SSZZ + i]
    for i in range(3):
        es[ES_SZY + i] -= es[ES_SSZY + i]
    es[ES_NW] -= es[ES_SNW]
    for i in range(SUMS_SIZE):
        es[ES_SSZP + i] = 0.0
    es[ES_SEED_IN] = SEED_IN_NONE
