"""Payload-change decision of the robust estimator: alarm, candidate and Wald decision (see `estimator`).

An alarm (the score test of `estimator._equation_block` over its threshold) keeps the current estimate
as the old hypothesis and starts a candidate from the data since the most likely change time
(`relocate`; or, with `change_relocate_s` 0, from the recent window's data); the candidate becomes
the output only while its Wald statistic against the old estimate holds, and replaces the old data
when clearly better supported. A detected change never throws the estimate back to the prior.

A change too small for the score test (about 1 kg) is seen by the window check (`window`): when
its z^2 of c_m stays over `drift_alarm` the drift alarm starts a candidate from the window's sums
instead. That candidate is decided on the same z^2, continued on its data, against `drift_accept`.
"""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel._jit import cold_kernel, kernel
from evarobot_lowlevel.estimation.linalg import inv3, quadratic3
from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK, carried_information, gmm_solve
from evarobot_lowlevel.estimation.robust.hac import discount_lags
from evarobot_lowlevel.estimation.robust.layout import (BS_ALARMS, BS_CAND, BS_CHANGES, BS_DRIFT, BS_DRIFT_OVER,
                                                        BS_HOLDOFF, BS_NBLOCKS, BS_OVER, BS_STAT, BS_USE, BS_WALD,
                                                        BS_WALD_OVER, CD_PERSIST_BLOCKS, EQ_PRIOR_VAR, EQ_THETA0,
                                                        ES_CCOV, ES_CNW, ES_COMEGA, ES_COMTH, ES_CSZP, ES_CSZY, ES_CSZZ,
                                                        ES_CTHETA, ES_DSZP, ES_FROZEN, ES_G, ES_GMM, ES_GWORK, ES_H,
                                                        ES_LAM, ES_LRV, ES_NW, ES_OCOV, ES_OMEGA, ES_OMTH, ES_OTHETA,
                                                        ES_SEED_IN, ES_SIGMA2, ES_SSZP, ES_SZP, ES_SZY, ES_SZZ,
                                                        ES_THETA, ES_WIN, ES_WORK_A, ES_WORK_AINV, ES_WSZP, RC_ACCEPT,
                                                        RC_ACCEPT_BLOCKS, RC_CAND_MAX, RC_CAND_MIN_BLOCKS, RC_CARRY,
                                                        RC_CARRY_CD, RC_CD_THR, RC_COMMIT, RC_COMMIT_BLOCKS,
                                                        RC_DISCOUNT, RC_DRIFT_ACCEPT, RC_DRIFT_ACCEPT_BLOCKS,
                                                        RC_DRIFT_ALARM, RC_DRIFT_ALARM_BLOCKS, RC_DRIFT_COMMIT_BLOCKS,
                                                        RC_EQ_V, RC_EQ_W, RC_HOLDOFF, RC_RELOCATE_SLOTS,
                                                        SEED_IN_CANDIDATE, SEED_IN_CANDIDATE_KEPT, SEED_IN_ESTIMATE,
                                                        SEED_IN_NONE, SUMS_SIZE)
from evarobot_lowlevel.estimation.robust.noise import commit_noise, drop_noise_span, end_noise_start
from evarobot_lowlevel.estimation.robust.relocate import clear_ring, relocate
from evarobot_lowlevel.estimation.robust.sums import (_sandwich, _solve, _solve_sums, gmm_scale, remove_seed,
                                                      seed_in_candidate)
from evarobot_lowlevel.estimation.robust.window import (WINDOW_WORK, candidate_resolves, candidate_z2,
                                                        clear_checkpoints, keep_window_reference, window_statistic,
                                                        window_sums)


@kernel
def _start_candidate(es: np.ndarray, rc: np.ndarray, eq: int, source: int, seed: float) -> None:
    """Alarm: keep the current estimate as the old hypothesis; the candidate starts from recent data.

    `source`, `seed`: ES_WSZP, SEED_IN_CANDIDATE (the change alarm: the last `change_seed_s`, a seed that
    fades out again); ES_WIN, SEED_IN_NONE (the change alarm: the data since the change time,
    `relocate`, all the candidate's own); ES_WIN, SEED_IN_CANDIDATE_KEPT (the drift alarm: the
    window's last 8-9 s, kept; it is mostly after the change).
    """
    a, ainv = es[ES_WORK_A : ES_WORK_A + 9], es[ES_WORK_AINV : ES_WORK_AINV + 9]
    for i in range(3):
        es[ES_OTHETA + i] = es[ES_THETA + i]
        es[ES_CTHETA + i] = es[ES_THETA + i]
    for i in range(SUMS_SIZE):  # S_zphi, S_zy, S_zz, weight
        es[ES_CSZP + i] = es[source + i]
    if es[ES_SEED_IN] == SEED_IN_ESTIMATE:  # the last change's seed, still fading: out of the estimate at once
        remove_seed(es)
    for i in range(SUMS_SIZE):  # the seed, to fade out again (sums.fade_seed)
        es[ES_SSZP + i] = es[source + i] if seed != SEED_IN_NONE else 0.0
    es[ES_SEED_IN] = seed
    es[ES_FROZEN] = 1.0
    end_noise_start(es, False)  # the noise statistics stay as they are while the candidate is open
    scale = es[ES_SIGMA2] * es[ES_LRV]
    ocov = es[ES_OCOV : ES_OCOV + 9]
    g = es[ES_GWORK : ES_GWORK + GMM_WORK]
    if es[ES_GMM] > 0.0:  # the old estimate itself carries information from before its own change
        ok = gmm_solve(es[ES_SZP : ES_SZP + 9], es[ES_SZY : ES_SZY + 3], es[ES_SZZ : ES_SZZ + 9],
                       gmm_scale(es, rc, eq), rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3],
                       rc[eq + EQ_THETA0 : eq + EQ_THETA0 + 3],
                       es[ES_OMEGA : ES_OMEGA + 9], es[ES_OMTH : ES_OMTH + 3], g, ainv[0:3], ocov)
    else:
        ok = _sandwich(es[ES_SZP : ES_SZP + 9], es[ES_SZZ : ES_SZZ + 9], es[ES_LAM : ES_LAM + 3],
                       rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3], scale, a, ainv, ocov)
    if not ok:
        for i in range(9):
            ocov[i] = 0.0
    comega, comth = es[ES_COMEGA : ES_COMEGA + 9], es[ES_COMTH : ES_COMTH + 3]
    cd_std = rc[RC_CARRY_CD] if eq == RC_EQ_V else 0.0
    carried_information(es[ES_OTHETA : ES_OTHETA + 3], ocov, rc[eq + EQ_THETA0 + 2], cd_std, comega, comth)


@kernel
def _candidate_wald(es: np.ndarray, rc: np.ndarray, eq: int) -> float:
    """Candidate theta (data since the alarm, weak prior at the old estimate) and its Wald statistic.

    W = d' (P_cand + P_old)^-1 d, d = theta_cand - theta_old: chi-square(3) if the payload did not change.
    """
    a, ainv = es[ES_WORK_A : ES_WORK_A + 9], es[ES_WORK_AINV : ES_WORK_AINV + 9]
    lam = es[ES_LAM : ES_LAM + 3]
    if rc[RC_CARRY] > 0.0:  # GMM form with the old segment's payload-independent ratios (gmm)
        # Its prior: the old estimate with the nominal prior's spread (a stronger prior measured worse).
        if not gmm_solve(es[ES_CSZP : ES_CSZP + 9], es[ES_CSZY : ES_CSZY + 3], es[ES_CSZZ : ES_CSZZ + 9],
                         gmm_scale(es, rc, eq), rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3],
                         es[ES_OTHETA : ES_OTHETA + 3], es[ES_COMEGA : ES_COMEGA + 9], es[ES_COMTH : ES_COMTH + 3],
                         es[ES_GWORK : ES_GWORK + GMM_WORK], es[ES_CTHETA : ES_CTHETA + 3], es[ES_CCOV : ES_CCOV + 9]):
            return 0.0
    elif not _solve_sums(es[ES_CSZP : ES_CSZP + 9], es[ES_CSZY : ES_CSZY + 3], lam, es[ES_OTHETA : ES_OTHETA + 3],
                       a, ainv, es[ES_CTHETA : ES_CTHETA + 3]):
        return 0.0
    scale = es[ES_SIGMA2] * es[ES_LRV]
    # Prior variance of the candidate: its prior is the old estimate, as uncertain as that is.
    # The prior's share (its wide spread) keeps P_cand large, and W small, until the data speak.
    if rc[RC_CARRY] == 0.0 and not _sandwich(es[ES_CSZP : ES_CSZP + 9], es[ES_CSZZ : ES_CSZZ + 9], lam,
                                             rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3], scale, a, ainv,
                                             es[ES_CCOV : ES_CCOV + 9]):
        return 0.0
    for i in range(9):
        a[i] = es[ES_CCOV + i] + es[ES_OCOV + i]
    if inv3(a, ainv) == 0.0:
        return 0.0
    d0 = es[ES_CTHETA] - es[ES_OTHETA]
    d1 = es[ES_CTHETA + 1] - es[ES_OTHETA + 1]
    d2 = es[ES_CTHETA + 2] - es[ES_OTHETA + 2]
    return quadratic3(d0, d1, d2, ainv)


@kernel
def _discount(es: np.ndarray, kappa: float, carry: bool) -> None:
    """Accepted change: the candidate's data (since the alarm) replace the old; `kappa` of the old is kept.

    With `carry` the candidate's carried information (gmm) stays with the new estimate.
    """
    for i in range(9):
        es[ES_SZP + i] = kappa * es[ES_SZP + i] + es[ES_CSZP + i]
        es[ES_SZZ + i] = kappa * kappa * es[ES_SZZ + i] + es[ES_CSZZ + i]
        es[ES_H + i] = 0.0
    for i in range(3):
        es[ES_SZY + i] = kappa * es[ES_SZY + i] + es[ES_CSZY + i]
        es[ES_G + i] = 0.0
        es[ES_THETA + i] = es[ES_CTHETA + i]
    es[ES_NW] = kappa * es[ES_NW] + es[ES_CNW]
    discount_lags(es, kappa)
    clear_checkpoints(es)
    clear_ring(es)
    for i in range(SUMS_SIZE):  # the drift check starts again from the new estimate's data
        es[ES_DSZP + i] = es[ES_CSZP + i]
    if seed_in_candidate(es):  # with the candidate's data
        es[ES_SEED_IN] = SEED_IN_ESTIMATE
    if carry:  # the new estimate keeps the old segment's payload-independent information
        for i in range(9):
            es[ES_OMEGA + i] = es[ES_COMEGA + i]
        for i in range(3):
            es[ES_OMTH + i] = es[ES_COMTH + i]
        es[ES_GMM] = 1.0



@kernel
def _commit(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray) -> None:
    """The candidate replaces the old estimate (a detected change)."""
    _discount(esv, rc[RC_DISCOUNT], rc[RC_CARRY] > 0.0)
    _discount(esw, rc[RC_DISCOUNT], rc[RC_CARRY] > 0.0)
    commit_noise(esv)  # the new payload's noise statistics (`noise`)
    commit_noise(esw)
    _solve(esv, rc, RC_EQ_V)
    _solve(esw, rc, RC_EQ_W)
    bs[BS_CHANGES] += 1.0
    bs[BS_HOLDOFF] = rc[RC_HOLDOFF]


@cold_kernel  # once per block, and large: a call of its own keeps the 1 kHz loop small
def change_test(bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray, stat: float) -> None:
    """Alarm, candidate and decision: a detected change never throws the estimate back to the prior.

    An alarm (score statistic over its threshold for CD_PERSIST_BLOCKS blocks) keeps the current
    estimate as the old hypothesis and starts a candidate from the data since the most likely change
    time (`relocate.relocate`; the recent window's if none is found); the old
    estimate keeps learning from every block. While the candidate's Wald statistic against the old
    estimate stays over RC_ACCEPT (for RC_ACCEPT_BLOCKS blocks, counted once the candidate holds
    RC_CAND_MIN_BLOCKS blocks of data) the candidate is the output
    (BS_USE). It replaces the old estimate for good (a change, BS_CHANGES) when the statistic
    passes RC_COMMIT, or once it has been the output for RC_COMMIT_BLOCKS blocks in a row, or at the
    end of its life (RC_CAND_MAX blocks) if it is the output then; otherwise it is dropped and
    nothing was lost. The drift alarm (BS_DRIFT, the window's z^2, over RC_DRIFT_ALARM for
    RC_DRIFT_ALARM_BLOCKS blocks, not counting blocks while the score test is over its threshold) starts
    the candidate from the window's sums; its decision is the same but on the candidate's z^2 against the
    estimate before the window (`window.candidate_z2`, RC_DRIFT_ACCEPT held RC_DRIFT_ACCEPT_BLOCKS,
    RC_DRIFT_COMMIT_BLOCKS, no commit at once).
    """
    bs[BS_STAT] = stat
    bs[BS_NBLOCKS] += 1.0
    bs[BS_DRIFT] = -1.0
    if bs[BS_CAND] > 0.0:
        bs[BS_CAND] += 1.0
        wald = _candidate_wald(esv, rc, RC_EQ_V) + _candidate_wald(esw, rc, RC_EQ_W)
        bs[BS_WALD] = wald
        accept, commit, commit_blocks = rc[RC_ACCEPT], rc[RC_COMMIT], rc[RC_COMMIT_BLOCKS]
        accept_blocks = rc[RC_ACCEPT_BLOCKS]
        if esv[ES_SEED_IN] == SEED_IN_CANDIDATE_KEPT:  # a window candidate: the window's test, continued
            wald = candidate_z2(esv) if candidate_resolves(esv, rc) else 0.0  # too noisy: never the output
            accept, commit, commit_blocks = rc[RC_DRIFT_ACCEPT], np.inf, rc[RC_DRIFT_COMMIT_BLOCKS]
            accept_blocks = rc[RC_DRIFT_ACCEPT_BLOCKS]
        if wald > accept and esv[ES_CNW] >= rc[RC_CAND_MIN_BLOCKS]:
            bs[BS_WALD_OVER] += 1.0
        else:
            bs[BS_WALD_OVER] = 0.0
            bs[BS_USE] = 0.0
        if bs[BS_WALD_OVER] >= accept_blocks:
            bs[BS_USE] = 1.0
        end = bs[BS_CAND] > rc[RC_CAND_MAX]
        held = bs[BS_WALD_OVER] >= accept_blocks + commit_blocks
        if bs[BS_USE] > 0.0 and (wald > commit or held or end):
            _commit(bs, esv, esw, rc)
            end = True
        if end:
            esv[ES_FROZEN] = 0.0
            esw[ES_FROZEN] = 0.0
            for es in (esv, esw):
                drop_noise_span(es)
                if seed_in_candidate(es):
                    es[ES_SEED_IN] = SEED_IN_NONE  # a dropped candidate's seed went with it
            bs[BS_CAND] = 0.0
            bs[BS_USE] = 0.0
            bs[BS_WALD] = 0.0
            bs[BS_WALD_OVER] = 0.0
            bs[BS_OVER] = 0.0
        return
    if bs[BS_HOLDOFF] > 0.0:
        bs[BS_HOLDOFF] -= 1.0
    else:
        if rc[RC_CD_THR] > 0.0 and stat > rc[RC_CD_THR]:
            bs[BS_OVER] += 1.0
        else:
            bs[BS_OVER] = 0.0
        if rc[RC_DRIFT_ALARM] > 0.0:
            bs[BS_DRIFT] = window_statistic(esv, rc, RC_EQ_V, np.empty(WINDOW_WORK))
            if not bs[BS_DRIFT] > rc[RC_DRIFT_ALARM]:
                bs[BS_DRIFT_OVER] = 0.0
            elif bs[BS_OVER] == 0.0:  # while the change test sees something, its alarm comes first
                bs[BS_DRIFT_OVER] += 1.0
    source, seed = -1, SEED_IN_NONE
    if bs[BS_OVER] >= CD_PERSIST_BLOCKS:
        source, seed = ES_WSZP, SEED_IN_CANDIDATE
        if rc[RC_RELOCATE_SLOTS] > 0.0 and relocate(esv, esw, rc):
            source, seed = ES_WIN, SEED_IN_NONE  # the data since the most likely change time (ES_WIN of both)
    elif rc[RC_DRIFT_ALARM] > 0.0 and bs[BS_DRIFT_OVER] >= rc[RC_DRIFT_ALARM_BLOCKS] and window_sums(esw) >= 0:
        source, seed = ES_WIN, SEED_IN_CANDIDATE_KEPT  # a change too small for the alarm, seen by the window check
    if source >= 0:
        bs[BS_OVER] = 0.0
        bs[BS_DRIFT_OVER] = 0.0
        bs[BS_ALARMS] += 1.0
        bs[BS_CAND] = 1.0
        if seed == SEED_IN_CANDIDATE_KEPT:
            keep_window_reference(esv)
        _start_candidate(esv, rc, RC_EQ_V, source, seed)
        _start_candidate(esw, rc, RC_EQ_W, source, seed)

