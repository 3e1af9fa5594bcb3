"""Controller kernels: speed limiter, R_r^w, model feedforward and the per-wheel PI with anti-windup (eq. 27)."""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import inline_kernel
from evarobot_lowlevel.control import feedforward as ff
from evarobot_lowlevel.control.feedforward import feedforward_voltages

# Controller constant vector layout.
# CC_AW_*: back-calculation gain 1/(K_I T_t), 0 = none.
CC_KP_R, CC_KI_R, CC_KP_L, CC_KI_L, CC_VSUP, CC_MODE, CC_AW_R, CC_AW_L, CC_H = range(9)
CC_R, CC_SEP = 9, 10
# Feedforward (control/feedforward.py): on/off, R_a, eta K_b, 1/(eta K_t), eta^2 b_m.
CC_FF, CC_RES, CC_EMF, CC_INV_KT, CC_VISC = 11, 12, 13, 14, 15
# Per-wheel radius multipliers (right, left): a wheel's radius is CC_R x its multiplier.
CC_K_R, CC_K_L = 16, 17
CC_SIZE = 18
MODE_BACK_CALCULATION, MODE_CONDITIONAL = 0.0, 1.0

# Limiter constant vector layout: velocity and acceleration bounds (+-inf when disabled).
LC_V_MIN, LC_V_MAX, LC_A_MIN, LC_A_MAX, LC_W_MIN, LC_W_MAX, LC_AW_MIN, LC_AW_MAX = range(8)
LC_SIZE = 8

# Controller state: integrators (rad) right/left, last limited command v/w, feedforward model
# (m_eff, J_eff, m d; written by control.feedforward), last feedforward voltages right/left, the share
# of the feedforward applied (1; adaptive mode lowers it while the model is in doubt).
CS_I_R, CS_I_L, CS_V, CS_W, CS_MEFF, CS_JEFF, CS_MD, CS_FF_R, CS_FF_L, CS_FF_GAIN = range(10)
CS_SIZE = 10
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
