"""Window check of the robust estimator: the last 8-9 s of data against the estimate as it stood before them.

A change too small for the score test (about 1 kg) is found soonest by a rectangular window of recent data
tested against the data before it (bench/bench_robust_detection.py). The state keeps every block's sums
since the start (ES_TSZP, never forgotten) and, every CP_BLOCKS blocks, a checkpoint of them with the
estimate's theta and covariance. The window is the data since the oldest of N_CP checkpoints:

    S_win = S(now) - S(checkpoint),  theta_ref, P_ref = the estimate at the checkpoint

solved in the GMM form of `gmm` with theta_ref's friction ratio and c_d carried, as a candidate
is. Its statistic is the squared z of c_m alone, z^2 = (c_m,win - c_m,ref)^2 / (P_win,cc + P_ref,cc):
the window and the reference hold no block in common. The drift alarm (`change.change_test`)
starts a candidate from S_win (ES_WIN) and keeps theta_ref, P_ref (ES_WREF). The candidate is decided on
the same z^2, continued on its data (`candidate_z2`), and only while its payload std is small enough to
resolve a small change (`candidate_resolves`: on rough floors a window is too noisy for that, and its
rare large excursions are not changes). A change clears the checkpoints, which hold the old estimate.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.robust.drift import drift_runs, finite_covariance
from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK, carried_information, gmm_solve
from evarobot_lowlevel.estimation.robust.layout import (CP_BLOCKS, CP_COV, CP_SIZE, CP_SUMS, CP_THETA, EQ_PRIOR_VAR,
                                                        EQ_THETA0, ES_CCOV, ES_CP, ES_CP_BLOCKS, ES_CP_COUNT, ES_CP_NEW,
                                                        ES_CTHETA, ES_THETA, ES_TSZP, ES_WIN, ES_WREF, N_CP,
                                                        RC_CARRY_CD, RC_DRIFT_STD_R, RC_EQ_V, SUMS_NW, SUMS_SIZE,
                                                        SUMS_ZP, SUMS_ZY, SUMS_ZZ)
from evarobot_lowlevel.estimation.robust.sums import CW_A, CW_AINV, CW_GMM, CW_SIZE, estimate_covariance, gmm_scale
from evarobot_lowlevel.state_layouts import Layout

# Scratch of `c_m_z2` and `window_statistic`.
SCRATCH = Layout('WZ_', (
    ('WZ_OMEGA', 9, "the carried information Omega (3x3)"),
    ('WZ_OMTH', 3, 'Omega theta_c'),
    ('WZ_GMM', GMM_WORK, 'scratch of `gmm` (GM_*)'),
    ('WZ_THETA', 3, "the window's theta"),
    ('WZ_COV', 9, 'its covariance'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
WZ_OMEGA = 0  # 9 slots: the carried information Omega (3x3)
WZ_OMTH = 9  # 3 slots: Omega theta_c
WZ_GMM = 12  # 42 slots: scratch of `gmm` (GM_*)
WZ_THETA = 54  # 3 slots: the window's theta
WZ_COV = 57  # 9 slots: its covariance
WZ_SIZE = 66
# --- end of generated ---
WINDOW_WORK = WZ_SIZE  # scratch floats of `c_m_z2` and `window_statistic`
C_M = 2  # theta index of c_m (both equations' input gain)
C_MM = 3 * C_M + C_M  # c_m's variance in a flat 3x3 covariance


@kernel
def add_block_sums(es: np.ndarray, y: float, p: tuple, z: tuple) -> None:
    """Add one block (output y, regressors p, instruments z) to the sums since the start."""
    for i in range(3):
        es[ES_TSZP + SUMS_ZY + i] += z[i] * y
        for j in range(3):
            es[ES_TSZP + SUMS_ZP + 3 * i + j] += z[i] * p[j]
            es[ES_TSZP + SUMS_ZZ + 3 * i + j] += z[i] * z[j]
    es[ES_TSZP + SUMS_NW] += 1.0


@kernel
def ring_advance(es: np.ndarray, at_blocks: int, at_new: int, at_count: int, every: int, n: int) -> int:
    """Count a block of a ring of n entries taken every `every` blocks; the slot due now, or -1."""
    es[at_blocks] += 1.0
    if es[at_blocks] < every:
        return -1
    es[at_blocks] = 0.0
    slot = (int(es[at_new]) + 1) % n
    es[at_new] = slot
    es[at_count] = min(es[at_count] + 1.0, n)
    return slot


@kernel
def ring_clear(es: np.ndarray, at_blocks: int, at_count: int) -> None:
    """Empty a ring (`ring_advance`): its next entry comes a full period (that call's `every` blocks) from now."""
    es[at_count] = 0.0
    es[at_blocks] = 0.0


@kernel
def push_checkpoint(es: np.ndarray, rc: np.ndarray, eq: int) -> None:
    """Every CP_BLOCKS blocks: store the sums since the start with the estimate's theta and covariance.

    Only the v-equation's covariance is read (`keep_window_reference`); the w-equation's stays NaN.
    """
    slot = ring_advance(es, ES_CP_BLOCKS, ES_CP_NEW, ES_CP_COUNT, CP_BLOCKS, N_CP)
    if slot < 0:
        return
    base = ES_CP + slot * CP_SIZE
    for i in range(SUMS_SIZE):
        es[base + CP_SUMS + i] = es[ES_TSZP + i]
    for i in range(3):
        es[base + CP_THETA + i] = es[ES_THETA + i]
    cov = es[base + CP_COV : base + CP_COV + 9]
    work = np.empty(CW_SIZE)
    if eq != RC_EQ_V or not estimate_covariance(es, rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3],
                                                rc[eq + EQ_THETA0 : eq + EQ_THETA0 + 3], work[CW_A : CW_A + 9],
                                                work[CW_AINV : CW_AINV + 9], work[CW_GMM : CW_SIZE], cov, False):
        for i in range(9):
            cov[i] = np.nan


@kernel
def clear_checkpoints(es: np.ndarray) -> None:
    """A change: the checkpoints hold the old estimate; the window starts again."""
    ring_clear(es, ES_CP_BLOCKS, ES_CP_COUNT)


@kernel
def _oldest(es: np.ndarray) -> int:
    """Offset of the oldest checkpoint (the window's start)."""
    return ES_CP + ((int(es[ES_CP_NEW]) + 1) % N_CP) * CP_SIZE


@kernel
def window_sums(es: np.ndarray) -> int:
    """ES_WIN = the sums since the oldest checkpoint; returns that checkpoint's offset (-1 if not N_CP yet)."""
    if es[ES_CP_COUNT] < N_CP:
        return -1
    base = _oldest(es)
    for i in range(SUMS_SIZE):
        es[ES_WIN + i] = es[ES_TSZP + i] - es[base + CP_SUMS + i]
    return base


@kernel
def keep_window_reference(es: np.ndarray) -> None:
    """A window candidate starts: keep the estimate at the window's start (theta, covariance) in ES_WREF."""
    base = _oldest(es)
    for i in range(12):
        es[ES_WREF + i] = es[base + CP_THETA + i]


@kernel
def _z2(theta: float, var: float, theta_ref: float, var_ref: float) -> float:
    """(theta - theta_ref)^2 / (var + var_ref), -1 if that variance is not positive."""
    v = var + var_ref
    if not v > 0.0:
        return -1.0
    d = theta - theta_ref
    return d * d / v


@kernel
def candidate_z2(es: np.ndarray) -> float:
    """z^2 of c_m, a window candidate (ES_CTHETA, ES_CCOV as `_candidate_wald` left them) against ES_WREF.

    The window's statistic continued on the candidate's data: chi-square(1) if the payload did not change.
    """
    return max(_z2(es[ES_CTHETA + C_M], es[ES_CCOV + C_MM], es[ES_WREF + C_M], es[ES_WREF + 3 + C_MM]), 0.0)


@kernel
def candidate_resolves(es: np.ndarray, rc: np.ndarray) -> bool:
    """A window candidate's payload std is at most `drift_max_std_kg` (RC_DRIFT_STD_R; 0: no limit).

    c_m = 1 / (r m_eff) (the v-equation), so std(m_eff) = std(c_m) / (r c_m^2).
    """
    if not rc[RC_DRIFT_STD_R] > 0.0:
        return True
    c_m = es[ES_CTHETA + C_M]
    return math.sqrt(max(es[ES_CCOV + C_MM], 0.0)) <= rc[RC_DRIFT_STD_R] * c_m * c_m


@kernel
def c_m_z2(es: np.ndarray, rc: np.ndarray, eq: int, sums: np.ndarray, theta_ref: np.ndarray, cov_ref: np.ndarray,
           work: np.ndarray) -> float:
    """z^2 of c_m, the data in `sums` (SUMS_SIZE) against theta_ref, cov_ref, which carry their friction ratio
    and c_d (`gmm`); -1 if it cannot be solved. `work`: WINDOW_WORK floats of scratch.
    """
    if not finite_covariance(cov_ref):
        return -1.0
    omega, omth, g = work[WZ_OMEGA : WZ_OMEGA + 9], work[WZ_OMTH : WZ_OMTH + 3], work[WZ_GMM : WZ_GMM + GMM_WORK]
    theta, cov = work[WZ_THETA : WZ_THETA + 3], work[WZ_COV : WZ_COV + 9]
    cd_std = rc[RC_CARRY_CD] if eq == RC_EQ_V else 0.0
    carried_information(theta_ref, cov_ref, rc[eq + EQ_THETA0 + 2], cd_std, omega, omth)
    if not gmm_solve(sums[SUMS_ZP : SUMS_ZP + 9], sums[SUMS_ZY : SUMS_ZY + 3], sums[SUMS_ZZ : SUMS_ZZ + 9],
                     gmm_scale(es, rc, eq), rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3], theta_ref,
                     omega, omth, g, theta, cov):
        return -1.0
    return _z2(theta[C_M], cov[C_MM], theta_ref[C_M], cov_ref[C_MM])


@kernel
def window_statistic(es: np.ndarray, rc: np.ndarray, eq: int, work: np.ndarray) -> float:
    """z^2 of c_m, the window against the estimate at its start (module docstring); -1 where it does not run.

    Fills ES_WIN. `work`: WINDOW_WORK floats of scratch.
    """
    if not drift_runs(es, rc):
        return -1.0
    base = window_sums(es)
    if base < 0:
        return -1.0
    return c_m_z2(es, rc, eq, es[ES_WIN : ES_WIN + SUMS_SIZE], es[base + CP_THETA : base + CP_THETA + 3],
                  es[base + CP_COV : base + CP_COV + 9], work)
