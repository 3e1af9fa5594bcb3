"""Model feedforward per wheel (eq. 24 with eq. 1-3) and the adaptive choice of the model's m, J_t, d.

Readable formulation of `feedforward_voltages` (reference v, w and their rates a, alpha; m_eff and
J_eff include the rotor reflected through the gearbox, docs/model.md):

    tau_sum  = r (m_eff a + m d w^2)                 eq. (24a) solved for the wheel torques
    tau_diff = (2 r / L) (J_eff alpha - m d v w)     eq. (24b)
    tau_{r,l} = k_{r,l} (tau_sum +- tau_diff) / 2 + eta^2 b_m w_{r,l}     viscous friction of the rotor
    E_{r,l}  = R_a tau_{r,l} / (eta K_t) + eta K_b w_{r,l}        eq. (1)-(3) at di/dt = 0

The rates come from the limited command itself (backward difference over one period), so the
feedforward asks only for what the limiter lets through, and any cmd_vel source works.

Adaptive mode (`adapt_values`, `adapt_health`): each estimate (payload mass, J_t, d) is weighed
against the nominal value by its variance: used = nominal + w (estimate - nominal) with
w = s0^2 / (s0^2 + s^2 + spread^2), s0 the prior spread of the nominal value, s the estimator's
standard deviation, `spread` how much the estimate itself moved over the last `spread_time_s` (an
estimate that wanders more than its interval says is not trusted). Used values are clamped to a
physical range and rate-limited; with no excitation, a change just detected, or no standard deviation
received yet, the target is the nominal robot. The spread is kept through a detected change, so an
estimate that jumps to a new payload is trusted only as it settles.

While the model is in doubt (any of those fallbacks) the whole feedforward is also scaled down toward
the PI alone, to `doubt_gain` (0 = PI alone), at `gain_rate` per second each way: with the payload's
CoM unknown, the nominal robot (and even its back-emf part alone) can track worse than the PI alone,
whose inertial lag and Coriolis error partly cancel (README, issue 9). The gain lives in the
controller state at `i_meff + GAIN_OFFSET` (control.kernels.CS_FF_GAIN).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.state_layouts import Layout

FF_NONE, FF_NOMINAL, FF_ADAPTIVE = 0, 1, 2
FF_MODES = ('none', 'nominal', 'adaptive')

# Adaptive state; each triple is (payload, J_t, d).
ADAPTIVE = Layout('FA_', (
    ('FA_USED', 3, 'the values used'),
    ('FA_MEAN', 3, 'EWMA mean of each estimate'),
    ('FA_VAR', 3, 'EWMA variance of each estimate'),
    ('FA_STD', 3, "the estimator's standard deviations"),
    ('FA_HOLD', 1, 'hold time left (s)'),
    ('FA_CHANGES', 1, 'last change count'),
    ('FA_EXC', 1, 'excitation'),
    ('FA_HAVE_STD', 1, 'standard deviations came (1)'),
    ('FA_REASON', 1, 'fallback reason (REASON_*)'),
    ('FA_HAVE_VALUE', 1, 'an estimate came (1)'),
    ('FA_GAIN', 1, 'share of the feedforward applied (1 = all, doubt_gain while the model is in doubt)'),
    ('FA_MIN_EXC', 1, 'the excitation threshold for the estimator that reports (its figures differ)'),
))
REASON_OK, REASON_NO_STD, REASON_EXCITATION, REASON_CHANGE, REASON_NO_VALUE = 0.0, 1.0, 2.0, 3.0, 4.0
REASONS = ('estimates', 'no standard deviation yet', 'low excitation', 'payload change in progress',
           'no estimate yet')

# Adaptive constants; each triple is (payload, J_t, d).
ADAPTIVE_CONSTANTS = Layout('FAC_', (
    ('FAC_NOM', 3, 'nominal values (payload 0)'),
    ('FAC_S0', 3, 'prior spread'),
    ('FAC_LOW', 3, 'lower bounds'),
    ('FAC_HIGH', 3, 'upper bounds'),
    ('FAC_RATE', 3, 'rate limits (per s)'),
    ('FAC_SPREAD_S', 1, 'the spread time constant (s)'),
    ('FAC_HOLD_S', 1, 'hold time after a change (s)'),
    ('FAC_ROBOT_M', 1, 'bare robot mass (kg)'),
    ('FAC_EXTRA_M', 1, 'reflected rotor mass (kg)'),
    ('FAC_EXTRA_J', 1, 'reflected rotor inertia (kg m^2)'),
    ('FAC_MIN_EXC', 1, 'the excitation below which the estimate is not used'),
    ('FAC_DOUBT_GAIN', 1, 'feedforward share while in doubt'),
    ('FAC_GAIN_RATE', 1, 'its rate of change (1/s)'),
    ('FAC_MIN_EXC_PAPER', 1, "the excitation threshold for the paper estimator's figure"),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
FA_USED = 0  # 3 slots: the values used
FA_MEAN = 3  # 3 slots: EWMA mean of each estimate
FA_VAR = 6  # 3 slots: EWMA variance of each estimate
FA_STD = 9  # 3 slots: the estimator's standard deviations
FA_HOLD = 12  # 1 slot: hold time left (s)
FA_CHANGES = 13  # 1 slot: last change count
FA_EXC = 14  # 1 slot: excitation
FA_HAVE_STD = 15  # 1 slot: standard deviations came (1)
FA_REASON = 16  # 1 slot: fallback reason (REASON_*)
FA_HAVE_VALUE = 17  # 1 slot: an estimate came (1)
FA_GAIN = 18  # 1 slot: share of the feedforward applied (1 = all, doubt_gain while the model is in doubt)
FA_MIN_EXC = 19  # 1 slot: the excitation threshold for the estimator that reports (its figures differ)
FA_SIZE = 20
FAC_NOM = 0  # 3 slots: nominal values (payload 0)
FAC_S0 = 3  # 3 slots: prior spread
FAC_LOW = 6  # 3 slots: lower bounds
FAC_HIGH = 9  # 3 slots: upper bounds
FAC_RATE = 12  # 3 slots: rate limits (per s)
FAC_SPREAD_S = 15  # 1 slot: the spread time constant (s)
FAC_HOLD_S = 16  # 1 slot: hold time after a change (s)
FAC_ROBOT_M = 17  # 1 slot: bare robot mass (kg)
FAC_EXTRA_M = 18  # 1 slot: reflected rotor mass (kg)
FAC_EXTRA_J = 19  # 1 slot: reflected rotor inertia (kg m^2)
FAC_MIN_EXC = 20  # 1 slot: the excitation below which the estimate is not used
FAC_DOUBT_GAIN = 21  # 1 slot: feedforward share while in doubt
FAC_GAIN_RATE = 22  # 1 slot: its rate of change (1/s)
FAC_MIN_EXC_PAPER = 23  # 1 slot: the excitation threshold for the paper estimator's figure
FAC_SIZE = 24
# --- end of generated ---
GAIN_OFFSET = 5  # the feedforward gain's index in the controller state, after m_eff (CS_FF_GAIN - CS_MEFF)


@kernel
def model_into_state(cs: np.ndarray, i_meff: int, payload_kg: float, inertia_kg_m2: float, d_m: float,
                     fac: np.ndarray) -> None:
    """Write m_eff, J_eff and m d of a payload / J_t / d into the controller state (from index i_meff)."""
    mass = fac[FAC_ROBOT_M] + payload_kg
    cs[i_meff] = mass + fac[FAC_EXTRA_M]
    cs[i_meff + 1] = inertia_kg_m2 + fac[FAC_EXTRA_J]
    cs[i_meff + 2] = mass * d_m


@kernel
def feedforward_voltages(v: float, w: float, a: float, alpha: float, m_eff: float, j_eff: float, md: float,
                         r: float, sep: float, res: float, emf: float, inv_kt: float, visc: float,
                         k_r: float, k_l: float) -> tuple[float, float]:
    """Armature voltages (right, left) that the body and motor models need for (v, w, dv/dt, dw/dt).

    `r` is the nominal radius, a wheel's own r k_r / r k_l (its force times its radius is its torque).
    """
    tau_sum = r * (m_eff * a + md * w * w)  # eq. (24a)
    tau_diff = 2.0 * r / sep * (j_eff * alpha - md * v * w)  # eq. (24b)
    w_r = (v + 0.5 * sep * w) / r / k_r  # eq. (7)
    w_l = (v - 0.5 * sep * w) / r / k_l
    tau_r = 0.5 * (tau_sum + tau_diff) * k_r + visc * w_r
    tau_l = 0.5 * (tau_sum - tau_diff) * k_l + visc * w_l
    return res * tau_r * inv_kt + emf * w_r, res * tau_l * inv_kt + emf * w_l  # eq. (1)-(3), steady current


@kernel
def adapt_health(fa: np.ndarray, fac: np.ndarray, std_pl: float, std_j: float, std_d: float,
                 excitation: float, changes: float, paper: bool) -> None:
    """Standard deviations, excitation and change count (the estimator's diagnostics; `paper`: its mode)."""
    if not (math.isfinite(std_pl) and math.isfinite(std_j) and math.isfinite(std_d)):
        std_pl, std_j, std_d = 1e6, 1e6, 1e6
    fa[FA_STD], fa[FA_STD + 1], fa[FA_STD + 2] = std_pl, std_j, std_d
    if fa[FA_HAVE_STD] > 0.0 and changes > fa[FA_CHANGES]:
        fa[FA_HOLD] = fac[FAC_HOLD_S]
    fa[FA_CHANGES] = changes
    fa[FA_EXC] = excitation if math.isfinite(excitation) else 0.0
    fa[FA_MIN_EXC] = fac[FAC_MIN_EXC_PAPER] if paper else fac[FAC_MIN_EXC]
    fa[FA_HAVE_STD] = 1.0


@kernel
def _reciprocal_std(std: float, value: float, i: int, fac: np.ndarray) -> float:
    """The std of the payload (i = 0) or J_t (i = 1) made honest for the estimators' reciprocal form; d as is.

    Both come from coefficients c = 1/(r m_eff) and L/(2 r J_eff), whose errors are the estimator's; a
    std s of x_eff is rel = s/x_eff of c. The upper end of the coefficient's 2-sigma interval is then at
    x_eff/(1 - 2 rel), so the std of x that this interval implies is s/(1 - 2 rel), and unbounded once the
    interval reaches c = 0 (rel >= 1/2): a far-off early estimate with a small linearised std (a J_t of
    0.003 +- 0.05 kg m^2 at 1 s, truth 0.36) then gets no weight.
    """
    if i == 0:
        x_eff = value + fac[FAC_ROBOT_M] + fac[FAC_EXTRA_M]
    elif i == 1:
        x_eff = value + fac[FAC_EXTRA_J]
    else:
        return std
    if not x_eff > 0.0:
        return math.inf
    rel = std / x_eff
    return std / (1.0 - 2.0 * rel) if rel < 0.5 else math.inf


@kernel
def adapt_values(fa: np.ndarray, fac: np.ndarray, cs: np.ndarray, i_meff: int, payload_kg: float,
                 inertia_kg_m2: float, d_m: float, dt: float) -> None:
    """One estimate (payload mass, J_t about P, d): update the used model in `cs`, rate-limited."""
    est = (payload_kg, inertia_kg_m2, d_m)
    finite = math.isfinite(payload_kg) and math.isfinite(inertia_kg_m2) and math.isfinite(d_m)
    if finite and inertia_kg_m2 > 0.0:
        beta = min(1.0, dt / fac[FAC_SPREAD_S]) if fac[FAC_SPREAD_S] > 0.0 else 1.0
        for i in range(3):
            # The spread is kept through a detected change: the estimate's move to the new payload counts
            # as wandering, so the new values are trusted as the estimate settles (measuring the spread anew
            # trusted them at once, while the estimator's m d is still low: README, issue 9).
            if fa[FA_HAVE_VALUE] == 0.0:
                fa[FA_MEAN + i] = est[i]
                fa[FA_VAR + i] = 0.0
            else:
                dev = est[i] - fa[FA_MEAN + i]
                fa[FA_MEAN + i] += beta * dev
                fa[FA_VAR + i] = (1.0 - beta) * (fa[FA_VAR + i] + beta * dev * dev)
        fa[FA_HAVE_VALUE] = 1.0
    if fa[FA_HOLD] > 0.0:
        fa[FA_HOLD] = max(0.0, fa[FA_HOLD] - dt)
    reason = REASON_OK
    if fa[FA_HAVE_VALUE] == 0.0:
        reason = REASON_NO_VALUE
    elif fa[FA_HAVE_STD] == 0.0:
        reason = REASON_NO_STD
    elif fa[FA_HOLD] > 0.0:
        reason = REASON_CHANGE
    elif fa[FA_EXC] < fa[FA_MIN_EXC]:
        reason = REASON_EXCITATION
    fa[FA_REASON] = reason
    for i in range(3):
        nominal = fac[FAC_NOM + i]
        target = nominal
        if reason == REASON_OK:
            s0 = fac[FAC_S0 + i] * fac[FAC_S0 + i]
            value = est[i] if finite else fa[FA_MEAN + i]
            std = _reciprocal_std(fa[FA_STD + i], value, i, fac)
            s2 = std * std + fa[FA_VAR + i]
            weight = s0 / (s0 + s2) if s0 + s2 > 0.0 and math.isfinite(s2) else 0.0
            target = nominal + weight * (value - nominal)
        target = min(max(target, fac[FAC_LOW + i]), fac[FAC_HIGH + i])
        step = fac[FAC_RATE + i] * dt
        used = fa[FA_USED + i]
        fa[FA_USED + i] = used + min(max(target - used, -step), step)
    model_into_state(cs, i_meff, fa[FA_USED], fa[FA_USED + 1], fa[FA_USED + 2], fac)
    goal = 1.0 if reason == REASON_OK else fac[FAC_DOUBT_GAIN]
    step = fac[FAC_GAIN_RATE] * dt
    fa[FA_GAIN] += min(max(goal - fa[FA_GAIN], -step), step)
    cs[i_meff + GAIN_OFFSET] = fa[FA_GAIN]


def initial_adaptive_state(fac: NDArray[np.float64]) -> NDArray[np.float64]:
    """Adaptive state at start: the nominal robot at full gain, nothing received."""
    fa = np.zeros(FA_SIZE)
    fa[FA_USED : FA_USED + 3] = fac[FAC_NOM : FAC_NOM + 3]
    fa[FA_GAIN] = 1.0
    fa[FA_MIN_EXC] = fac[FAC_MIN_EXC]
    fa[FA_REASON] = REASON_NO_VALUE
    return fa
