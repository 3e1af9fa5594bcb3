"""Controller kernels: speed limiter, R_r^w, model feedforward and the per-wheel PI with anti-windup (eq. 27)."""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import inline_kernel
from evarobot_lowlevel.control import feedforward as ff
from evarobot_lowlevel.control.feedforward import feedforward_voltages
from evarobot_lowlevel.state_layouts import Layout

MODE_BACK_CALCULATION, MODE_CONDITIONAL = 0.0, 1.0
# Controller constant vector.
CONSTANTS = Layout('CC_', (
    ('CC_KP_R', 1, 'proportional gain, right'),
    ('CC_KI_R', 1, 'integral gain, right'),
    ('CC_KP_L', 1, 'proportional gain, left'),
    ('CC_KI_L', 1, 'integral gain, left'),
    ('CC_VSUP', 1, 'supply voltage (V)'),
    ('CC_MODE', 1, 'anti-windup: MODE_BACK_CALCULATION or MODE_CONDITIONAL'),
    ('CC_AW_R', 1, 'back-calculation gain 1/(K_I T_t), right, 0 = none'),
    ('CC_AW_L', 1, 'back-calculation gain, left'),
    ('CC_H', 1, 'control period (s)'),
    ('CC_R', 1, 'wheel radius (m)'),
    ('CC_SEP', 1, 'wheel separation (m)'),
    ('CC_FF', 1, 'feedforward (control/feedforward.py) on (1) or off (0)'),
    ('CC_RES', 1, 'feedforward: R_a (ohm)'),
    ('CC_EMF', 1, 'feedforward: eta K_b'),
    ('CC_INV_KT', 1, 'feedforward: 1/(eta K_t)'),
    ('CC_VISC', 1, 'feedforward: eta^2 b_m'),
    ('CC_K_R', 1, "right wheel radius multiplier (its radius is CC_R x it)"),
    ('CC_K_L', 1, 'left wheel radius multiplier'),
))
# Limiter constant vector: velocity and acceleration bounds (+-inf when disabled).
LIMITS = Layout('LC_', (
    ('LC_V_MIN', 1, 'lowest v (m/s)'),
    ('LC_V_MAX', 1, 'highest v (m/s)'),
    ('LC_A_MIN', 1, 'lowest acceleration (m/s^2)'),
    ('LC_A_MAX', 1, 'highest acceleration (m/s^2)'),
    ('LC_W_MIN', 1, 'lowest w (rad/s)'),
    ('LC_W_MAX', 1, 'highest w (rad/s)'),
    ('LC_AW_MIN', 1, 'lowest angular acceleration (rad/s^2)'),
    ('LC_AW_MAX', 1, 'highest angular acceleration (rad/s^2)'),
))
# Controller state.
STATE = Layout('CS_', (
    ('CS_I_R', 1, 'integrator, right (rad)'),
    ('CS_I_L', 1, 'integrator, left (rad)'),
    ('CS_V', 1, 'last limited command v (m/s)'),
    ('CS_W', 1, 'last limited command w (rad/s)'),
    ('CS_MEFF', 1, 'feedforward model: m_eff (kg; written by control.feedforward)'),
    ('CS_JEFF', 1, 'feedforward model: J_eff (kg m^2)'),
    ('CS_MD', 1, 'feedforward model: m d (kg m)'),
    ('CS_FF_R', 1, 'last feedforward voltage, right (V)'),
    ('CS_FF_L', 1, 'last feedforward voltage, left (V)'),
    ('CS_FF_GAIN', 1, 'share of the feedforward applied (1; adaptive mode lowers it while the model is in doubt)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
CC_KP_R = 0  # 1 slot: proportional gain, right
CC_KI_R = 1  # 1 slot: integral gain, right
CC_KP_L = 2  # 1 slot: proportional gain, left
CC_KI_L = 3  # 1 slot: integral gain, left
CC_VSUP = 4  # 1 slot: supply voltage (V)
CC_MODE = 5  # 1 slot: anti-windup: MODE_BACK_CALCULATION or MODE_CONDITIONAL
CC_AW_R = 6  # 1 slot: back-calculation gain 1/(K_I T_t), right, 0 = none
CC_AW_L = 7  # 1 slot: back-calculation gain, left
CC_H = 8  # 1 slot: control period (s)
CC_R = 9  # 1 slot: wheel radius (m)
CC_SEP = 10  # 1 slot: wheel separation (m)
CC_FF = 11  # 1 slot: feedforward (control/feedforward.py) on (1) or off (0)
CC_RES = 12  # 1 slot: feedforward: R_a (ohm)
CC_EMF = 13  # 1 slot: feedforward: eta K_b
CC_INV_KT = 14  # 1 slot: feedforward: 1/(eta K_t)
CC_VISC = 15  # 1 slot: feedforward: eta^2 b_m
CC_K_R = 16  # 1 slot: right wheel radius multiplier (its radius is CC_R x it)
CC_K_L = 17  # 1 slot: left wheel radius multiplier
CC_SIZE = 18
LC_V_MIN = 0  # 1 slot: lowest v (m/s)
LC_V_MAX = 1  # 1 slot: highest v (m/s)
LC_A_MIN = 2  # 1 slot: lowest acceleration (m/s^2)
LC_A_MAX = 3  # 1 slot: highest acceleration (m/s^2)
LC_W_MIN = 4  # 1 slot: lowest w (rad/s)
LC_W_MAX = 5  # 1 slot: highest w (rad/s)
LC_AW_MIN = 6  # 1 slot: lowest angular acceleration (rad/s^2)
LC_AW_MAX = 7  # 1 slot: highest angular acceleration (rad/s^2)
LC_SIZE = 8
CS_I_R = 0  # 1 slot: integrator, right (rad)
CS_I_L = 1  # 1 slot: integrator, left (rad)
CS_V = 2  # 1 slot: last limited command v (m/s)
CS_W = 3  # 1 slot: last limited command w (rad/s)
CS_MEFF = 4  # 1 slot: feedforward model: m_eff (kg; written by control.feedforward)
CS_JEFF = 5  # 1 slot: feedforward model: J_eff (kg m^2)
CS_MD = 6  # 1 slot: feedforward model: m d (kg m)
CS_FF_R = 7  # 1 slot: last feedforward voltage, right (V)
CS_FF_L = 8  # 1 slot: last feedforward voltage, left (V)
CS_FF_GAIN = 9  # 1 slot: share of the feedforward applied (1; adaptive mode lowers it while the model is in doubt)
CS_SIZE = 10
# --- end of generated ---
assert CS_FF_GAIN == CS_MEFF + ff.GAIN_OFFSET


@inline_kernel
def limit_command(v_cmd: float, w_cmd: float, cs: np.ndarray, lc: np.ndarray, h: float) -> tuple[float, float]:
    """Clamp velocity, then rate-limit against the previous command; remembers the result in `cs`."""
    v = min(max(v_cmd, lc[LC_V_MIN]), lc[LC_V_MAX])
    w = min(max(w_cmd, lc[LC_W_MIN]), lc[LC_W_MAX])
    v = cs[CS_V] + min(max(v - cs[CS_V], lc[LC_A_MIN] * h), lc[LC_A_MAX] * h)
    w = cs[CS_W] + min(max(w - cs[CS_W], lc[LC_AW_MIN] * h), lc[LC_AW_MAX] * h)
    cs[CS_V] = v
    cs[CS_W] = w
    return v, w


@inline_kernel
def _pi_wheel(error: float, integ: float, kp: float, ki: float, aw_gain: float, ff: float,
              cc: np.ndarray) -> tuple[float, float]:
    """One wheel: voltage (saturated, feedforward `ff` included) and the next integrator value.

    Anti-windup sees the total command, so the integrator stops where PI + feedforward saturate.
    """
    supply = cc[CC_VSUP]
    h = cc[CC_H]
    raw = kp * error + ki * integ  # eq. (27)
    if cc[CC_FF] != 0.0:
        raw = raw + ff
    out = min(max(raw, -supply), supply)
    if cc[CC_MODE] == MODE_CONDITIONAL:
        # Integrate only while unsaturated or when the error drives the output back inside.
        if out == raw or (raw > supply and error < 0.0) or (raw < -supply and error > 0.0):
            integ += h * error
    else:
        integ += h * (error + aw_gain * (out - raw))
    return out, integ


@inline_kernel
def pi_step(
    w_ref_r: float, w_ref_l: float, w_meas_r: float, w_meas_l: float, cs: np.ndarray, cc: np.ndarray,
    ff_r: float = 0.0, ff_l: float = 0.0,
) -> tuple[float, float]:
    """Voltages (right, left) for wheel-speed references and measurements; 0 V for non-finite input."""
    if not (
        math.isfinite(w_ref_r) and math.isfinite(w_ref_l) and math.isfinite(w_meas_r) and math.isfinite(w_meas_l)
    ):
        return 0.0, 0.0
    u_r, i_r = _pi_wheel(w_ref_r - w_meas_r, cs[CS_I_R], cc[CC_KP_R], cc[CC_KI_R], cc[CC_AW_R], ff_r, cc)
    u_l, i_l = _pi_wheel(w_ref_l - w_meas_l, cs[CS_I_L], cc[CC_KP_L], cc[CC_KI_L], cc[CC_AW_L], ff_l, cc)
    cs[CS_I_R] = i_r
    cs[CS_I_L] = i_l
    return u_r, u_l


@inline_kernel
def wheel_references(v: float, w: float, cc: np.ndarray) -> tuple[float, float]:
    """Wheel-speed references (right, left) from the body command through R_r^w, eq. (7)."""
    inv_r, sep = 1.0 / cc[CC_R], cc[CC_SEP]
    return (v + 0.5 * sep * w) * inv_r / cc[CC_K_R], (v - 0.5 * sep * w) * inv_r / cc[CC_K_L]


@inline_kernel
def control_step(
    v_cmd: float, w_cmd: float, w_meas_r: float, w_meas_l: float, cs: np.ndarray, cc: np.ndarray, lc: np.ndarray
) -> tuple[float, float, float, float]:
    """Full controller step: limits, R_r^w, feedforward, PI. Returns (E_right, E_left, w_ref_right, w_ref_left)."""
    if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
        return 0.0, 0.0, math.nan, math.nan
    v_prev, w_prev = cs[CS_V], cs[CS_W]
    h = cc[CC_H]
    v, w = limit_command(v_cmd, w_cmd, cs, lc, h)
    ref_r, ref_l = wheel_references(v, w, cc)
    ff_r, ff_l = 0.0, 0.0
    if cc[CC_FF] != 0.0:
        inv_h = 1.0 / h
        ff_r, ff_l = feedforward_voltages(v, w, (v - v_prev) * inv_h, (w - w_prev) * inv_h, cs[CS_MEFF],
                                          cs[CS_JEFF], cs[CS_MD], cc[CC_R], cc[CC_SEP], cc[CC_RES], cc[CC_EMF],
                                          cc[CC_INV_KT], cc[CC_VISC], cc[CC_K_R], cc[CC_K_L])
        ff_r, ff_l = ff_r * cs[CS_FF_GAIN], ff_l * cs[CS_FF_GAIN]
        cs[CS_FF_R], cs[CS_FF_L] = ff_r, ff_l
    e_r, e_l = pi_step(ref_r, ref_l, w_meas_r, w_meas_l, cs, cc, ff_r, ff_l)
    return e_r, e_l, ref_r, ref_l
