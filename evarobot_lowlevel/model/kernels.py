"""Discrete plant step at the control period: exact ZOH for the motor+body linear part, Heun for the rest.

The electrical time constant L_a/R_a (1.16 ms) is about the 1 ms period (docs/model.md), so the linear part
(v, i_r+i_l) and (w, i_r-i_l) is discretised exactly with the matrix exponential; the small nonlinear
terms m*d*w^2 and m*d*v*w are averaged over the step by a predictor-corrector.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.model.encoder import DS_LEFT, DS_RIGHT, encoder_step

# Layout of the plant constant vector (see model.plant.plant_constants).
PC_PHI_S, PC_GAM_S, PC_PHI_D, PC_GAM_D = 0, 4, 8, 12
PC_R, PC_SEP, PC_M, PC_D, PC_VSUP, PC_ILIM = 16, 17, 18, 19, 20, 21
PC_RES, PC_EMF, PC_KT, PC_H, PC_CPR, PC_MEFF, PC_JEFF, PC_VISC = 22, 23, 24, 25, 26, 27, 28, 29
PC_INV_R = 30  # 1/r: the loop is latency-bound, multiplications beat divisions
PC_VEL_METHOD, PC_TIMER_RES = 31, 32  # encoder speed method (model.encoder) and edge timer resolution
PC_Q, PC_INV_Q, PC_INV_TIMER_RES = 33, 34, 35  # 2 pi / counts_per_rev, its inverse, 1 / timer resolution
PC_SIZE = 36

# Layout of the measurement vector a motor driver reports.
MEAS_POS_L, MEAS_POS_R, MEAS_VEL_L, MEAS_VEL_R, MEAS_EFF_L, MEAS_EFF_R = range(6)
MEAS_SIZE = 6


@kernel
def clamp(value: float, low: float, high: float) -> float:
    """Clamp value into [low, high]."""
    return min(max(value, low), high)


@kernel
def applied_voltage(command_v: float, wheel_speed_rad_s: float, pc: np.ndarray) -> float:
    """Voltage the driver applies: 0 V for a non-finite command, +-supply, optional current limit."""
    if not math.isfinite(command_v):
        return 0.0
    supply = pc[PC_VSUP]
    volts = clamp(command_v, -supply, supply)
    limit = pc[PC_ILIM]
    if limit > 0.0:
        # Driver limits the voltage so that the steady current at this back-emf stays within +-limit.
        emf = pc[PC_EMF] * wheel_speed_rad_s
        volts = clamp(volts, emf - pc[PC_RES] * limit, emf + pc[PC_RES] * limit)
        volts = clamp(volts, -supply, supply)
    return volts


@kernel
def wheel_speeds(v: float, w: float, pc: np.ndarray) -> tuple[float, float]:
    """Wheel angular speeds (right, left) from body velocities, eq. (7)."""
    inv_r, sep = pc[PC_INV_R], pc[PC_SEP]
    return (v + 0.5 * sep * w) * inv_r, (v - 0.5 * sep * w) * inv_r


@kernel
def _mode_step(p: np.ndarray, base: int, gam: int, a: float, b: float, e_in: float, f_in: float) -> tuple[float, float]:
    """One exact ZOH step of a 2-state mode: [a, b]' = Phi [a, b] + Gamma [e_in, f_in]."""
    a1 = p[base] * a + p[base + 1] * b + p[gam] * e_in + p[gam + 1] * f_in
    b1 = p[base + 2] * a + p[base + 3] * b + p[gam + 2] * e_in + p[gam + 3] * f_in
    return a1, b1


@kernel
def plant_step(state: np.ndarray, e_r: float, e_l: float, dist_r: float, dist_l: float, pc: np.ndarray) -> None:
    """Advance `state` in place by one control period with applied voltages and disturbance torques."""
    h, inv_r, sep = pc[PC_H], pc[PC_INV_R], pc[PC_SEP]
    md = pc[PC_M] * pc[PC_D]
    x, y, yaw, v, w, i_r, i_l = state[0], state[1], state[2], state[3], state[4], state[5], state[6]
    e_s, e_d = e_r + e_l, e_r - e_l
    i_s, i_d = i_r + i_l, i_r - i_l
    f_dist = (dist_r + dist_l) * inv_r
    m_dist = 0.5 * sep * (dist_r - dist_l) * inv_r
    f0 = -md * w * w + f_dist  # eq. (24a) Coriolis term
    m0 = md * v * w + m_dist  # eq. (24b) Coriolis term
    v1, is1 = _mode_step(pc, PC_PHI_S, PC_GAM_S, v, i_s, e_s, f0)
    w1, id1 = _mode_step(pc, PC_PHI_D, PC_GAM_D, w, i_d, e_d, m0)
    f_avg = 0.5 * (f0 - md * w1 * w1 + f_dist)
    m_avg = 0.5 * (m0 + md * v1 * w1 + m_dist)
    v1, is1 = _mode_step(pc, PC_PHI_S, PC_GAM_S, v, i_s, e_s, f_avg)
    w1, id1 = _mode_step(pc, PC_PHI_D, PC_GAM_D, w, i_d, e_d, m_avg)
    yaw1 = yaw + 0.5 * h * (w + w1)
    yaw_mid = 0.5 * (yaw + yaw1)
    v_avg = 0.5 * (v + v1)
    state[0] = x + h * v_avg * math.cos(yaw_mid)  # eq. (6)
    state[1] = y + h * v_avg * math.sin(yaw_mid)
    state[2] = yaw1
    state[3] = v1
    state[4] = w1
    state[5] = 0.5 * (is1 + id1)
    state[6] = 0.5 * (is1 - id1)
    w_avg = 0.5 * (w + w1)
    state[7] += h * (v_avg + 0.5 * sep * w_avg) * inv_r
    state[8] += h * (v_avg - 0.5 * sep * w_avg) * inv_r


@kernel
def quantise(angle_rad: float, counts_per_rev: float) -> float:
    """Encoder reading of a wheel angle: whole counts (ideal when counts_per_rev is 0)."""
    if counts_per_rev <= 0.0:
        return angle_rad
    step = 2.0 * math.pi / counts_per_rev
    return math.floor(angle_rad / step) * step


@kernel
def measure(state: np.ndarray, meas: np.ndarray, ds: np.ndarray, pc: np.ndarray, t0_s: float) -> None:
    """Update `meas` (left, right order, as joint_states) after the period [t0, t0 + h] of the plant.

    Position is the encoder reading and velocity the driver's estimate from the counts
    (model.encoder; `ds` is the driver state), or both exact for ideal encoders (counts_per_rev 0);
    effort is eta*K_t*i (N m).
    """
    cpr = pc[PC_CPR]
    if cpr > 0.0:
        h, method, res = pc[PC_H], pc[PC_VEL_METHOD], pc[PC_TIMER_RES]
        q, inv_q, inv_res = pc[PC_Q], pc[PC_INV_Q], pc[PC_INV_TIMER_RES]
        pos_l, vel_l = encoder_step(ds, DS_LEFT, state[8], t0_s, h, q, inv_q, method, res, inv_res)
        pos_r, vel_r = encoder_step(ds, DS_RIGHT, state[7], t0_s, h, q, inv_q, method, res, inv_res)
        meas[MEAS_POS_L], meas[MEAS_VEL_L] = pos_l, vel_l
        meas[MEAS_POS_R], meas[MEAS_VEL_R] = pos_r, vel_r
    else:
        w_r, w_l = wheel_speeds(state[3], state[4], pc)
        meas[MEAS_VEL_L] = w_l
        meas[MEAS_VEL_R] = w_r
        meas[MEAS_POS_L] = state[8]
        meas[MEAS_POS_R] = state[7]
    meas[MEAS_EFF_L] = pc[PC_KT] * state[6]
    meas[MEAS_EFF_R] = pc[PC_KT] * state[5]
