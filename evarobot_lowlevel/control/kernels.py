"""Controller kernels: speed limiter, R_r^w, and the per-wheel PI with anti-windup (eq. 27)."""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel

# Controller constant vector layout.
# CC_AW_*: back-calculation gain 1/(K_I T_t), 0 = none.
CC_KP_R, CC_KI_R, CC_KP_L, CC_KI_L, CC_VSUP, CC_MODE, CC_AW_R, CC_AW_L, CC_H = range(9)
CC_R, CC_SEP = 9, 10
CC_SIZE = 11
MODE_BACK_CALCULATION, MODE_CONDITIONAL = 0.0, 1.0

# Limiter constant vector layout: velocity and acceleration bounds (+-inf when disabled).
LC_V_MIN, LC_V_MAX, LC_A_MIN, LC_A_MAX, LC_W_MIN, LC_W_MAX, LC_AW_MIN, LC_AW_MAX = range(8)
LC_SIZE = 8

# Controller state: integrators (rad) right/left, last limited command v/w.
CS_I_R, CS_I_L, CS_V, CS_W = range(4)
CS_SIZE = 4


@kernel
def limit_command(v_cmd: float, w_cmd: float, cs: np.ndarray, lc: np.ndarray, h: float) -> tuple[float, float]:
    """Clamp velocity, then rate-limit against the previous command; remembers the result in `cs`."""
    v = min(max(v_cmd, lc[LC_V_MIN]), lc[LC_V_MAX])
    w = min(max(w_cmd, lc[LC_W_MIN]), lc[LC_W_MAX])
    v = cs[CS_V] + min(max(v - cs[CS_V], lc[LC_A_MIN] * h), lc[LC_A_MAX] * h)
    w = cs[CS_W] + min(max(w - cs[CS_W], lc[LC_AW_MIN] * h), lc[LC_AW_MAX] * h)
    cs[CS_V] = v
    cs[CS_W] = w
    return v, w


@kernel
def _pi_wheel(error: float, integ: float, kp: float, ki: float, aw_gain: float, cc: np.ndarray) -> tuple[float, float]:
    """One wheel: voltage (saturated) and the next integrator value."""
    supply = cc[CC_VSUP]
    h = cc[CC_H]
    raw = kp * error + ki * integ  # eq. (27)
    out = min(max(raw, -supply), supply)
    if cc[CC_MODE] == MODE_CONDITIONAL:
        # Integrate only while unsaturated or when the error drives the output back inside.
        if out == raw or (raw > supply and error < 0.0) or (raw < -supply and error > 0.0):
            integ += h * error
    else:
        integ += h * (error + aw_gain * (out - raw))
    return out, integ


@kernel
def pi_step(
    w_ref_r: float, w_ref_l: float, w_meas_r: float, w_meas_l: float, cs: np.ndarray, cc: np.ndarray
) -> tuple[float, float]:
    """Voltages (right, left) for wheel-speed references and measurements; 0 V for non-finite input."""
    if not (
        math.isfinite(w_ref_r) and math.isfinite(w_ref_l) and math.isfinite(w_meas_r) and math.isfinite(w_meas_l)
    ):
        return 0.0, 0.0
    u_r, i_r = _pi_wheel(w_ref_r - w_meas_r, cs[CS_I_R], cc[CC_KP_R], cc[CC_KI_R], cc[CC_AW_R], cc)
    u_l, i_l = _pi_wheel(w_ref_l - w_meas_l, cs[CS_I_L], cc[CC_KP_L], cc[CC_KI_L], cc[CC_AW_L], cc)
    cs[CS_I_R] = i_r
    cs[CS_I_L] = i_l
    return u_r, u_l


@kernel
def wheel_references(v: float, w: float, cc: np.ndarray) -> tuple[float, float]:
    """Wheel-speed references (right, left) from the body command through R_r^w, eq. (7)."""
    inv_r, sep = 1.0 / cc[CC_R], cc[CC_SEP]
    return (v + 0.5 * sep * w) * inv_r, (v - 0.5 * sep * w) * inv_r


@kernel
def control_step(
    v_cmd: float, w_cmd: float, w_meas_r: float, w_meas_l: float, cs: np.ndarray, cc: np.ndarray, lc: np.ndarray
) -> tuple[float, float, float, float]:
    """Full controller step: limits, R_r^w, PI. Returns (E_right, E_left, w_ref_right, w_ref_left)."""
    if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
        return 0.0, 0.0, math.nan, math.nan
    v, w = limit_command(v_cmd, w_cmd, cs, lc, cc[CC_H])
    ref_r, ref_l = wheel_references(v, w, cc)
    e_r, e_l = pi_step(ref_r, ref_l, w_meas_r, w_meas_l, cs, cc)
    return e_r, e_l, ref_r, ref_l
