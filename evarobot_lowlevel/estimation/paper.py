"""The paper's estimator: RLS with forgetting (eq. 20-23) on the regressor of eq. (26)."""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import inline_kernel
from evarobot_lowlevel.state_layouts import Layout

N_PHI = 6
# State vector layout (the constants below the table are generated from it: evarobot_lowlevel.state_layouts).
PAPER = Layout('PS_', (
    ('PS_THETA', 2 * N_PHI, 'Theta (6x2, row-major)'),
    ('PS_P', N_PHI * N_PHI, 'covariance P (6x6)'),
    ('PS_PREV', N_PHI, 'previous regressor'),
    ('PS_HAVE', 1, '1 once a sample was seen'),
    ('PS_E_V', 1, 'prediction error of v (m/s)'),
    ('PS_E_W', 1, 'prediction error of w (rad/s)'),
    ('PS_COUNT', 1, 'samples used'),
    ('PS_SSE_V', 1, 'forgetting sum of squared errors of v'),
    ('PS_SSE_W', 1, 'forgetting sum of squared errors of w'),
    ('PS_SCRATCH', N_PHI, 'P * phi, no allocation on the 1 kHz path'),
    ('PS_PHI', N_PHI, "the regressor scaled to this sample's interval"),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
PS_THETA = 0  # 12 slots: Theta (6x2, row-major)
PS_P = 12  # 36 slots: covariance P (6x6)
PS_PREV = 48  # 6 slots: previous regressor
PS_HAVE = 54  # 1 slot: 1 once a sample was seen
PS_E_V = 55  # 1 slot: prediction error of v (m/s)
PS_E_W = 56  # 1 slot: prediction error of w (rad/s)
PS_COUNT = 57  # 1 slot: samples used
PS_SSE_V = 58  # 1 slot: forgetting sum of squared errors of v
PS_SSE_W = 59  # 1 slot: forgetting sum of squared errors of w
PS_SCRATCH = 60  # 6 slots: P * phi, no allocation on the 1 kHz path
PS_PHI = 66  # 6 slots: the regressor scaled to this sample's interval
PS_SIZE = 72
# --- end of generated ---


def paper_initial_state(theta0: np.ndarray, rho0: float) -> np.ndarray:
    """State with Theta = theta0 (6x2) and P(0) = rho0 * I (Sec. V)."""
    ps = np.zeros(PS_SIZE)
    ps[PS_THETA : PS_THETA + 12] = np.asarray(theta0, dtype=float).ravel()
    ps[PS_P : PS_P + 36] = (rho0 * np.eye(N_PHI)).ravel()
    return ps


@inline_kernel  # inlined: the loop's contracted arithmetic reaches across the call (_jit.inline_kernel)
def paper_update(ps: np.ndarray, dt: float, v: float, w: float, tau_sum: float, tau_diff: float, gamma: float,
                 h: float, tau_mean: bool) -> bool:
    """One sample, `dt` after the previous one: update with y = [v(k), w(k)] against the previous regressor.

    Theta keeps the paper's meaning at the nominal period h (eq. 26). For an interval dt the Euler
    step is v(k) = v(k-1) + (dt/h) (Phi^T Theta - v(k-1)), so with s = dt/h the regression is
    y = [v(k), w(k)] - (1 - s) [v(k-1), w(k-1)] on s Phi(k-1), with gamma^s per sample; s = 1 is
    the paper's RLS exactly. With `tau_mean` the torques are means over the interval since the previous
    sample (formed from the applied voltage) and take the place of tau(k-1) in the regressor.
    Returns False (and changes nothing) for non-finite input or dt <= 0.
    """
    if not (math.isfinite(v) and math.isfinite(w) and math.isfinite(tau_sum) and math.isfinite(tau_diff)):
        return False
    if ps[PS_HAVE] > 0.0:
        if not (dt > 0.0 and math.isfinite(dt)):
            return False
        s = dt / h
        phi = ps[PS_PHI : PS_PHI + N_PHI]
        for i in range(N_PHI):
            phi[i] = s * ps[PS_PREV + i]
        if tau_mean:
            phi[2] = s * tau_sum
            phi[5] = s * tau_diff
        y_v = v - (1.0 - s) * ps[PS_PREV]
        y_w = w - (1.0 - s) * ps[PS_PREV + 3]
        g = gamma if s == 1.0 else gamma**s
        # e(k) = y(k) - Phi^T(k) Theta(k-1), eq. (23)
        pred_v = 0.0
        pred_w = 0.0
        for i in range(N_PHI):
            pred_v += phi[i] * ps[PS_THETA + 2 * i]
            pred_w += phi[i] * ps[PS_THETA + 2 * i + 1]
        e_v = y_v - pred_v
        e_w = y_w - pred_w
        pphi = ps[PS_SCRATCH : PS_SCRATCH + N_PHI]
        for i in range(N_PHI):
            acc = 0.0
            for j in range(N_PHI):
                acc += ps[PS_P + N_PHI * i + j] * phi[j]
            pphi[i] = acc
        denom = g
        for i in range(N_PHI):
            denom += phi[i] * pphi[i]
        for i in range(N_PHI):
            gain = pphi[i] / denom  # eq. (21)
            ps[PS_THETA + 2 * i] += gain * e_v  # eq. (20)
            ps[PS_THETA + 2 * i + 1] += gain * e_w
        for i in range(N_PHI):
            for j in range(i, N_PHI):
                # eq. (22), kept symmetric
                val = (ps[PS_P + N_PHI * i + j] - pphi[i] * pphi[j] / denom) / g
                ps[PS_P + N_PHI * i + j] = val
                ps[PS_P + N_PHI * j + i] = val
        ps[PS_E_V] = e_v
        ps[PS_E_W] = e_w
        ps[PS_COUNT] += 1.0
        ps[PS_SSE_V] = g * ps[PS_SSE_V] + e_v * e_v
        ps[PS_SSE_W] = g * ps[PS_SSE_W] + e_w * e_w
    # Phi^T(k) = [v, -w^2, tau_r + tau_l, w, v w, tau_r - tau_l], eq. (26)
    ps[PS_PREV] = v
    ps[PS_PREV + 1] = -w * w
    ps[PS_PREV + 2] = tau_sum
    ps[PS_PREV + 3] = w
    ps[PS_PREV + 4] = v * w
    ps[PS_PREV + 5] = tau_diff
    ps[PS_HAVE] = 1.0
    return True
