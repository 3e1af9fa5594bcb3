"""Carrying the payload-independent coefficients across a payload change, in GMM form (see `estimator`).

Friction and back-emf do not depend on the payload: c_v/c_m = -2 b_w/r and c_w/c_t = -b_w L/r
(eq. 24), whatever the mass and inertia. After a change these ratios are known from the old segment,
which makes a short window after the change several times more precise. They enter as information
Omega on the combinations q = (1, 0, -k) (k the old segment's ratio; q' theta = 0), and optionally
on c_d, in the symmetric normal equations of the efficient GMM estimate:

    (A' S_zz^-1 A / s2 + Sigma_0^-1 + Omega) theta = A' S_zz^-1 b / s2 + Sigma_0^-1 theta_0 + Omega theta_c

with A = S_zphi, b = S_zy, s2 = sigma^2 lrv. The matrix is symmetric positive definite (the prior
Sigma_0^-1 is), so no choice of data makes it singular; its inverse is the covariance. With Omega = 0
and a weak prior this is the IV estimate A^-1 b of `sums._solve_sums`.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import cold_kernel, kernel
from evarobot_lowlevel.estimation.linalg import inv3
from evarobot_lowlevel.state_layouts import Layout

# Scratch of `gmm_system` and `gmm_solve`.
SCRATCH = Layout('GM_', (
    ('GM_L', 9, 'Cholesky factor L of S_zz (3x3)'),
    ('GM_X', 9, 'X = L^-1 A (3x3)'),
    ('GM_Y', 3, 'L^-1 b'),
    ('GM_M', 9, 'the normal matrix M (3x3)'),
    ('GM_MINV', 9, 'M^-1 (3x3)'),
    ('GM_RHS', 3, 'the right-hand side'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
GM_L = 0  # 9 slots: Cholesky factor L of S_zz (3x3)
GM_X = 9  # 9 slots: X = L^-1 A (3x3)
GM_Y = 18  # 3 slots: L^-1 b
GM_M = 21  # 9 slots: the normal matrix M (3x3)
GM_MINV = 30  # 9 slots: M^-1 (3x3)
GM_RHS = 39  # 3 slots: the right-hand side
GM_SIZE = 42
# --- end of generated ---
GMM_WORK = GM_SIZE  # scratch floats of `gmm_solve`
CARRY_RATIO_REL = 0.01  # relative drift allowed of a carried friction ratio (measured: 0.2 % over 0-10 kg)
CHOL_TOL = 1e-12  # S_zz directions below this share of its largest diagonal carry no information


@kernel
def gmm_system(szp: np.ndarray, szy: np.ndarray, szz: np.ndarray, scale: float, prior_var: np.ndarray,
               theta_prior: np.ndarray, omega: np.ndarray, omth: np.ndarray, g: np.ndarray) -> bool:
    """Normal equations into g: M (GM_M) and rhs (GM_RHS) of the module's formula; False if no data scale.

    S_zz = L L' (Cholesky); A' S_zz^-1 A = X'X with X = L^-1 A, so S_zz is never inverted. A direction
    of S_zz without weight (pivot below CHOL_TOL of its largest diagonal) contributes nothing.
    """
    if not (scale > 0.0 and math.isfinite(scale)):
        return False
    el = g[GM_L : GM_L + 9]
    top = max(szz[0], szz[4], szz[8])
    for i in range(3):
        for j in range(i + 1):
            acc = szz[3 * i + j]
            for k in range(j):
                acc -= el[3 * i + k] * el[3 * j + k]
            if i == j:
                el[4 * i] = math.sqrt(acc) if acc > CHOL_TOL * top and top > 0.0 else 0.0
            else:
                el[3 * i + j] = acc / el[4 * j] if el[4 * j] > 0.0 else 0.0
        for j in range(i + 1, 3):
            el[3 * i + j] = 0.0
    x = g[GM_X : GM_X + 9]
    yv = g[GM_Y : GM_Y + 3]
    for i in range(3):  # forward substitution, row i of X = L^-1 A and of L^-1 b
        for j in range(3):
            acc = szp[3 * i + j]
            for k in range(i):
                acc -= el[3 * i + k] * x[3 * k + j]
            x[3 * i + j] = acc / el[4 * i] if el[4 * i] > 0.0 else 0.0
        acc = szy[i]
        for k in range(i):
            acc -= el[3 * i + k] * yv[k]
        yv[i] = acc / el[4 * i] if el[4 * i] > 0.0 else 0.0
    m = g[GM_M : GM_M + 9]
    rhs = g[GM_RHS : GM_RHS + 3]
    for j in range(3):
        acc_b = 0.0
        for i in range(3):
            acc_b += x[3 * i + j] * yv[i]
        rhs[j] = acc_b / scale + theta_prior[j] / prior_var[j] + omth[j]
        for k in range(3):
            acc = 0.0
            for i in range(3):
                acc += x[3 * i + j] * x[3 * i + k]
            m[3 * j + k] = acc / scale + omega[3 * j + k]
        m[4 * j] += 1.0 / prior_var[j]
    return math.isfinite(m[0] + m[4] + m[8] + rhs[0] + rhs[1] + rhs[2])


@cold_kernel  # at most a few calls per block: one compiled copy, not one inlined per call site
def gmm_solve(szp: np.ndarray, szy: np.ndarray, szz: np.ndarray, scale: float, prior_var: np.ndarray,
              theta_prior: np.ndarray, omega: np.ndarray, omth: np.ndarray, g: np.ndarray,
              theta: np.ndarray, cov: np.ndarray) -> bool:
    """theta = M^-1 rhs and cov = M^-1 (`gmm_system`); False (both untouched) if singular or not finite."""
    if not gmm_system(szp, szy, szz, scale, prior_var, theta_prior, omega, omth, g):
        return False
    mi = g[GM_MINV : GM_MINV + 9]
    if inv3(g[GM_M : GM_M + 9], mi) == 0.0:
        return False
    rhs = g[GM_RHS : GM_RHS + 3]
    t0 = mi[0] * rhs[0] + mi[1] * rhs[1] + mi[2] * rhs[2]
    t1 = mi[3] * rhs[0] + mi[4] * rhs[1] + mi[5] * rhs[2]
    t2 = mi[6] * rhs[0] + mi[7] * rhs[1] + mi[8] * rhs[2]
    if not math.isfinite(t0 + t1 + t2):
        return False
    theta[0], theta[1], theta[2] = t0, t1, t2
    for i in range(9):
        cov[i] = mi[i]
    return True


@kernel
def carried_information(theta: np.ndarray, cov: np.ndarray, c_ref: float, cd_std: float,
                        omega: np.ndarray, omth: np.ndarray) -> None:
    """Omega and Omega theta_c of the old segment's payload-independent coefficients (module docstring).

    The ratio k = theta_0/theta_2 (friction over the torque gain) with the variance of q' theta' =
    (k_true - k) c', c' <= c_ref (the largest torque gain, at no payload); `cd_std` > 0 also carries
    theta_1 (c_d of the v-equation) with that much drift. Nothing is carried from a degenerate estimate.
    """
    for i in range(9):
        omega[i] = 0.0
    for i in range(3):
        omth[i] = 0.0
    c2 = theta[2]
    if not (c2 > 0.0 and math.isfinite(theta[0] + theta[1] + c2) and cov[0] > 0.0 and cov[8] > 0.0):
        return
    k = theta[0] / c2
    gr0, gr2 = 1.0 / c2, -theta[0] / (c2 * c2)  # d k / d theta
    var_k = gr0 * gr0 * cov[0] + 2.0 * gr0 * gr2 * cov[2] + gr2 * gr2 * cov[8]
    c = max(c_ref, c2)
    var_q = c * c * (max(var_k, 0.0) + (CARRY_RATIO_REL * k) ** 2)
    if not (var_q > 0.0 and math.isfinite(var_q)):
        return
    q = (1.0, 0.0, -k)
    for i in range(3):
        for j in range(3):
            omega[3 * i + j] = q[i] * q[j] / var_q
    if cd_std > 0.0 and cov[4] > 0.0:
        var_d = cov[4] + cd_std * cd_std
        omega[4] += 1.0 / var_d
        omth[1] = theta[1] / var_d
