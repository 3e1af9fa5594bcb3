"""State layout of the robust estimator and the solvers of its block sums (see `robust`).

Flat arrays with index constants: the block state (BS_), the per-equation state (ES_) and the
configuration (RC_). The solvers turn the instrumental-variable sums into theta and its sandwich
covariance; the noise's colour is the Newey-West long-run variance factor of the residuals.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.linalg import inv3
from evarobot_lowlevel.estimation.robust_gmm import GMM_WORK, gmm_solve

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
BS_DRIFT = 35  # the window check's z^2 of c_m (robust_window) at this block (-1 while it does not run)
BS_DRIFT_OVER = 36  # consecutive blocks with BS_DRIFT over the drift alarm's threshold
BS_SIZE = 37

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
ES_OMEGA, ES_OMTH = ES_FROZEN + 1, ES_FROZEN + 10  # carried information Omega and Omega theta_c (robust_gmm)
ES_COMEGA, ES_COMTH = ES_OMTH + 3, ES_OMTH + 12  # the same for the open candidate
ES_GMM = ES_COMTH + 3  # 1 once a change carried information: theta solves the GMM normal equations
ES_GWORK = ES_GMM + 1  # scratch of robust_gmm
ES_LAM = ES_GWORK + GMM_WORK  # the prior's weight Lambda (diagonal) now: the nominal one + the fading early one
ES_EARLY = ES_LAM + 3  # share left of the early prior's weight (1 at the start, x RC_EARLY_GAMMA per block)
# What is left of a candidate's seed (the recent window at its alarm, partly from before the change):
# S_zphi, S_zy, S_zz, weight, and where it sits (SEED_IN_*); it fades out of those sums (`fade_seed`).
ES_SSZP = ES_EARLY + 1
ES_SSZY, ES_SSZZ, ES_SNW, ES_SEED_IN = ES_SSZP + 9, ES_SSZP + 12, ES_SSZP + 21, ES_SSZP + 22
# Drift check (`robust_drift`): the same sums over `drift_memory_s`, reset to the candidate's at a change.
ES_DSZP = ES_SEED_IN + 1
ES_DSZY, ES_DSZZ, ES_DNW = ES_DSZP + 9, ES_DSZP + 12, ES_DSZP + 21
SUMS_SIZE = 22  # S_zphi (9), S_zy (3), S_zz (9) and the weight (1): one set of block sums
# Window check (`robust_window`): every block's sums since the start (never forgotten), checkpoints of them
# every CP_BLOCKS blocks with the estimate as it stood (theta, covariance), and the window's sums.
CP_BLOCKS = 50  # blocks between checkpoints (1 s at 20 ms blocks)
N_CP = 9  # checkpoints kept: the window spans the last 8-9 s
CP_SIZE = SUMS_SIZE + 12  # one checkpoint: the sums, theta (3), covariance (9)
ES_SNAP = ES_DNW + 1  # a snapshot keeps an equation row up to here: all that an estimate is computed from
ES_TSZP = ES_SNAP  # sums since the start
ES_CP_NEW = ES_TSZP + SUMS_SIZE  # ring slot of the newest checkpoint
ES_CP_BLOCKS = ES_CP_NEW + 1  # blocks since the newest checkpoint
ES_CP_COUNT = ES_CP_BLOCKS + 1  # checkpoints stored since the start or the last change (at most N_CP)
ES_CP = ES_CP_COUNT + 1  # the ring: N_CP checkpoints
ES_WIN = ES_CP + N_CP * CP_SIZE  # the window's sums (since the oldest checkpoint), a drift alarm's seed
ES_WREF = ES_WIN + SUMS_SIZE  # a window candidate's reference: the estimate at the window's start (theta, cov)
# Change time (`robust_relocate`): the sums since the start every RING_BLOCKS blocks, the last N_RING of them.
RING_BLOCKS = 5  # blocks between ring entries (0.1 s at 20 ms blocks)
N_RING = 60  # entries kept: a change up to 6 s before its alarm can be located
ES_RING_NEW = ES_WREF + 12  # ring slot of the newest entry
ES_RING_BLOCKS = ES_RING_NEW + 1  # blocks since the newest entry
ES_RING_COUNT = ES_RING_BLOCKS + 1  # entries stored since the start or the last change (at most N_RING)
ES_SUMS_RING = ES_RING_COUNT + 1  # the ring: N_RING sets of sums
ES_SIZE = ES_SUMS_RING + N_RING * SUMS_SIZE
SEED_IN_NONE, SEED_IN_CANDIDATE, SEED_IN_ESTIMATE = 0.0, 1.0, 2.0
SEED_IN_CANDIDATE_KEPT = 3.0  # a drift alarm's seed: kept in the candidate, fades only after a commit

# Configuration.
RC_B, RC_H, RC_GAMMA, RC_CD_GAMMA, RC_CD_THR, RC_DISCOUNT, RC_HOLDOFF = range(7)
RC_EQ_V, RC_EQ_W = 7, 16  # each: theta0 (3), lambda diag (3), prior variance (3)
RC_FLOOR_V, RC_FLOOR_W = 25, 26  # residual variance floors of the change test
RC_ACCEPT, RC_ACCEPT_BLOCKS, RC_CAND_MAX = 27, 28, 29  # candidate: Wald threshold, persistence, life
RC_COMMIT = 30  # Wald statistic that replaces the old estimate at once
RC_SEED_GAMMA = 31  # forgetting of the recent data a candidate starts from
RC_COMMIT_BLOCKS = 32  # blocks the candidate must stay the output before it replaces the old estimate
RC_BLOCK_S = 33  # block length (s): a block closes at the first sample within half an interval of it
RC_CARRY = 34  # 1: a candidate and the estimate after a change carry the payload-independent ratios
RC_CARRY_CD = 35  # std of c_d's drift with which the v-equation's c_d is carried too, 0 = not carried
RC_EARLY_V, RC_EARLY_W = 36, 39  # each: the early prior's extra weight (3), added to lambda at the start
RC_EARLY_GAMMA = 42  # fade of the early prior's weight per block
RC_SEED_FADE = 43  # share of a candidate's seed kept per block (1 = kept for good)
RC_DRIFT_GAMMA = 44  # forgetting of the drift check's sums per block (0 = off)
RC_DRIFT_K = 45  # the drift check's share of the recent hypothesis is 1 - RC_DRIFT_K / W
RC_DRIFT_ALARM = 46  # drift alarm: the window's z^2 over which a candidate starts from its sums, 0 = off
RC_DRIFT_ALARM_BLOCKS = 47  # blocks in a row z^2 must stay over RC_DRIFT_ALARM
RC_DRIFT_ACCEPT, RC_DRIFT_COMMIT_BLOCKS = 48, 49  # a drift alarm's candidate: its z^2 threshold, blocks to commit
RC_DRIFT_STD_R = 50  # and its largest payload std (kg) times the wheel radius (m); 0 = no limit
RC_RELOCATE_SLOTS = 51  # ring entries a change alarm searches for the change time (0 = the seed instead)
RC_RELOCATE_MARGIN = 52  # the change time is the latest entry whose z^2 is within this of the largest
RC_CAND_MIN_BLOCKS = 53  # a candidate is the output only once it holds this many blocks of data
RC_DRIFT_ACCEPT_BLOCKS = 54  # blocks in a row a drift alarm's candidate must stay over RC_DRIFT_ACCEPT to be the output
RC_SIZE = 55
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
        es[ES_LAM + i] = rc[eq + 3 + i] + f * rc[early + i]


def initial_prior(es: np.ndarray, rc: np.ndarray, eq: int) -> None:
    """A fresh equation state: theta at the prior, the early prior at its full weight."""
    early = early_slot(eq)
    es[ES_THETA : ES_THETA + 3] = rc[eq : eq + 3]
    es[ES_EARLY] = 1.0
    es[ES_LAM : ES_LAM + 3] = rc[eq + 3 : eq + 6] + rc[early : early + 3]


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
    `robust_gmm` instead, with the prior Sigma_0 at theta0. The covariance is not needed on the
    1 kHz path: `covariance` computes it from a state row.
    """
    w = es[ES_WORK : ES_WORK + 27]
    if es[ES_GMM] > 0.0:
        g = es[ES_GWORK : ES_GWORK + GMM_WORK]
        gmm_solve(es[ES_SZP : ES_SZP + 9], es[ES_SZY : ES_SZY + 3], es[ES_SZZ : ES_SZZ + 9], gmm_scale(es, rc, eq),
                  rc[eq + 6 : eq + 9], rc[eq : eq + 3], es[ES_OMEGA : ES_OMEGA + 9], es[ES_OMTH : ES_OMTH + 3], g,
                  es[ES_THETA : ES_THETA + 3], g[30:39])
    else:
        _solve_sums(es[ES_SZP : ES_SZP + 9], es[ES_SZY : ES_SZY + 3], es[ES_LAM : ES_LAM + 3], rc[eq : eq + 3],
                    w[0:9], w[9:18], es[ES_THETA : ES_THETA + 3])
    dof = es[ES_NNW] - 3.0
    es[ES_SIGMA2] = es[ES_SSE] / dof if dof > 1.0 else 0.0
    es[ES_LRV] = _long_run(es)



@kernel
def estimate_covariance(row: np.ndarray, prior_var: np.ndarray, a: np.ndarray, ainv: np.ndarray, g: np.ndarray,
                        out: np.ndarray) -> bool:
    """out = covariance of the estimate's theta in an equation-state row (`robust.covariance`); False if singular.

    `a`, `ainv`: 9 floats of scratch each; `g`: GMM_WORK floats.
    """
    if row[ES_GMM] > 0.0:  # after a change that carried information: M^-1 of robust_gmm
        floor_scale = max(row[ES_SIGMA2], 1e-300) * row[ES_LRV]
        no_theta = ainv[0:3]  # M^-1 does not depend on the prior's mean
        for i in range(3):
            no_theta[i] = 0.0
        if gmm_solve(row[ES_SZP : ES_SZP + 9], row[ES_SZY : ES_SZY + 3], row[ES_SZZ : ES_SZZ + 9], floor_scale,
                     prior_var, no_theta, row[ES_OMEGA : ES_OMEGA + 9], row[ES_OMTH : ES_OMTH + 3], g, a, out):
            return True
    return _sandwich(row[ES_SZP : ES_SZP + 9], row[ES_SZZ : ES_SZZ + 9], row[ES_LAM : ES_LAM + 3], prior_var,
                     row[ES_SIGMA2] * row[ES_LRV], a, ainv, out)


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
