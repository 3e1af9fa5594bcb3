"""Drift check of the robust estimator: a change too small for the alarm widens the interval.

The estimate forgets over `memory_s` (minutes). A payload change too small to raise the alarm (about
1 kg) moves it only slowly, and its interval, as narrow as minutes of data make it, then misses the
truth for tens of seconds. The drift check re-estimates each equation's theta from the recent data
alone (the sums of `estimator._equation_block` over `drift_memory_s`, in the GMM form of `gmm`
with the estimate's friction ratios carried, as a candidate has them) and compares:

    d = theta_recent - theta,  z^2 = d_g^2 / P_recent,gg

with g = theta[2], the torque's gain (c_m, c_t: the payload's mass and inertia). z^2 stays small while
nothing changed (the recent data are part of the estimate's). The recent estimate borrows the estimate's
friction ratios and c_d, so d in their directions is noise, not a change. With the Wald statistic of all
three, d' P_recent^-1 d, the intervals after 1 kg changes held the truth in 94-95 % of the samples at a
steady 60 s half-width of 1.52 times the bound's; with z^2 of g, at 1.05 (`bench/bench_interval_tradeoff.py`,
seeds 5000). With the share pi = max(0, 1 - k / z^2) (k = `drift_threshold`)
of the recent hypothesis, the output's covariance is the mixture's second moment about the estimate:

    P_out = (1 - pi) P + pi (P + P_recent + d d') = P + pi (P_recent + d d')

The recent hypothesis' spread is P + P_recent, not P_recent alone: the recent estimate borrows the
estimate's friction ratios and c_d (and its prior is the estimate), so the estimate's error is in it
too. P_recent alone can be smaller than P in a direction the borrowed ratios pin (J_t before a change,
measured), and the mixture then narrowed the interval it was meant to widen; P_out >= P always.

The estimate itself is not moved (a recent window is several times noisier): only its interval widens,
as far as the recent data disagree with it. Not while a candidate is the output, and not while the
recent data are more than half of the estimate's (early in a run, after a change). It runs on
published rows only, not on the 1 kHz path. The drift alarm, which starts a candidate, has a test of
its own (`window`).
"""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.linalg import inv3, quadratic3
from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK, carried_information, gmm_solve
from evarobot_lowlevel.estimation.robust.layout import (EQ_PRIOR_VAR, EQ_THETA0, ES_DNW, ES_DSZP, ES_DSZY, ES_DSZZ,
                                                        ES_NW, RC_CARRY_CD, RC_DRIFT_GAMMA, RC_DRIFT_K, RC_EQ_V)
from evarobot_lowlevel.estimation.robust.sums import gmm_scale
from evarobot_lowlevel.state_layouts import Layout

RECENT_SHARE_MAX = 0.5  # no check while the recent data weigh more than this share of the estimate's
# Scratch of `recent_estimate`, and of `drift_row`.
RECENT_SCRATCH = Layout('RE_', (
    ('RE_OMEGA', 9, 'the carried information Omega (3x3)'),
    ('RE_OMTH', 3, 'Omega theta_c'),
    ('RE_GMM', GMM_WORK, 'scratch of `gmm` (GM_*)'),
    ('RE_PINV', 9, 'P_recent^-1 (3x3)'),
    ('RE_SPARE', 9, 'unused'),
))
DRIFT_SCRATCH = Layout('DR_', (
    ('DR_RECENT', 3, 'theta_recent'),
    ('DR_D', 3, 'd = theta_recent - theta'),
    ('DR_P_RECENT', 9, 'P_recent (3x3)'),
    ('DR_RECENT_WORK', RECENT_SCRATCH.size, 'scratch of `recent_estimate` (RE_*)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
RE_OMEGA = 0  # 9 slots: the carried information Omega (3x3)
RE_OMTH = 9  # 3 slots: Omega theta_c
RE_GMM = 12  # 42 slots: scratch of `gmm` (GM_*)
RE_PINV = 54  # 9 slots: P_recent^-1 (3x3)
RE_SPARE = 63  # 9 slots: unused
RE_SIZE = 72
DR_RECENT = 0  # 3 slots: theta_recent
DR_D = 3  # 3 slots: d = theta_recent - theta
DR_P_RECENT = 6  # 9 slots: P_recent (3x3)
DR_RECENT_WORK = 15  # 72 slots: scratch of `recent_estimate` (RE_*)
DR_SIZE = 87
# --- end of generated ---
DRIFT_ROW_WORK = DR_SIZE  # scratch floats of `drift_row`


@kernel
def drift_runs(row: np.ndarray, rc: np.ndarray) -> bool:
    """The check is on and the recent data weigh at most RECENT_SHARE_MAX of the estimate's."""
    return rc[RC_DRIFT_GAMMA] > 0.0 and row[ES_DNW] <= RECENT_SHARE_MAX * row[ES_NW]


@kernel
def finite_covariance(cov: np.ndarray) -> bool:
    """The diagonal of a 3x3 covariance is finite."""
    return bool(np.isfinite(cov[0] + cov[4] + cov[8]))


@kernel
def recent_estimate(row: np.ndarray, rc: np.ndarray, eq: int, theta: np.ndarray, cov: np.ndarray,
                    work: np.ndarray, theta_out: np.ndarray, cov_out: np.ndarray) -> float:
    """theta_recent, P_recent of one equation-state row; returns d' P_recent^-1 d (-1 if not solvable).

    `theta`, `cov`: the estimate and its covariance; `work`: RE_SIZE floats of scratch.
    """
    omega, omth, g = work[RE_OMEGA : RE_OMEGA + 9], work[RE_OMTH : RE_OMTH + 3], work[RE_GMM : RE_GMM + GMM_WORK]
    cd_std = rc[RC_CARRY_CD] if eq == RC_EQ_V else 0.0
    carried_information(theta, cov, rc[eq + EQ_THETA0 + 2], cd_std, omega, omth)
    if not gmm_solve(row[ES_DSZP : ES_DSZP + 9], row[ES_DSZY : ES_DSZY + 3], row[ES_DSZZ : ES_DSZZ + 9],
                     gmm_scale(row, rc, eq), rc[eq + EQ_PRIOR_VAR : eq + EQ_PRIOR_VAR + 3], theta, omega, omth, g,
                     theta_out, cov_out):
        return -1.0
    pinv = work[RE_PINV : RE_PINV + 9]
    if inv3(cov_out, pinv) == 0.0:
        return -1.0
    return quadratic3(theta_out[0] - theta[0], theta_out[1] - theta[1], theta_out[2] - theta[2], pinv)


@kernel
def _widen(cov: np.ndarray, d: np.ndarray, cov_recent: np.ndarray, pi: float) -> None:
    """P + pi (P_recent + d d') in place (module docstring)."""
    for i in range(3):
        for j in range(3):
            cov[3 * i + j] += pi * (cov_recent[3 * i + j] + d[i] * d[j])


@kernel
def drift_row(row: np.ndarray, rc: np.ndarray, eq: int, theta: np.ndarray, cov: np.ndarray, work: np.ndarray) -> float:
    """Widen one row's covariance `cov` (9) of equation `eq` about `theta` in place; returns the share pi.

    Rows early in a run or after a change, a covariance that is not finite, and every row with the check
    off keep P (pi = 0). `work`: DRIFT_ROW_WORK floats of scratch.
    """
    if not drift_runs(row, rc) or not finite_covariance(cov):
        return 0.0
    recent, d, p_recent = work[DR_RECENT : DR_RECENT + 3], work[DR_D : DR_D + 3], work[DR_P_RECENT : DR_P_RECENT + 9]
    wald = recent_estimate(row, rc, eq, theta, cov, work[DR_RECENT_WORK : DR_SIZE], recent, p_recent)
    if not wald >= 0.0 or not p_recent[8] > 0.0:  # not solvable (-1)
        return 0.0
    for i in range(3):
        d[i] = recent[i] - theta[i]
    z2 = d[2] * d[2] / p_recent[8]  # of the torque's gain alone (module docstring)
    k = rc[RC_DRIFT_K]
    if not z2 > k:
        return 0.0
    pi = 1.0 - k / z2
    _widen(cov, d, p_recent, pi)
    return pi
