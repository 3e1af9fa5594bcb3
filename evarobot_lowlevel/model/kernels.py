"""Discrete plant step at the control period: exact ZOH for the motor+body linear part, Heun for the rest.

The electrical time constant L_a/R_a (1.16 ms) is about the 1 ms period (docs/model.md), so the linear part
(v, i_r+i_l) and (w, i_r-i_l) is discretised exactly with the matrix exponential; the small nonlinear
terms m*d*w^2 and m*d*v*w are averaged over the step by a predictor-corrector.

Over 300 lines: a third of them the plant constants' and the measurement's tables and the constants
generated from them.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import inline_kernel
from evarobot_lowlevel.model.dynamics import (
    ST_I_L, ST_I_R, ST_TEMP_L, ST_TEMP_R, ST_TH_L, ST_TH_R, ST_V, ST_W, ST_X, ST_Y, ST_YAW,
)
from evarobot_lowlevel.model.encoder import DS_LEFT, DS_RIGHT, encoder_step
from evarobot_lowlevel.state_layouts import Layout

# Plant constant vector (see model.plant.plant_constants). A plant that is not the model (model.plant_params):
# PC_GENERAL 1 takes the general path, a 4-state exact ZOH of (v, w, i_r, i_l) with inputs (e_r, e_l, force,
# moment) in PC_PHI4 / PC_GAM4; per-wheel 1/radius (PC_INV_R is the right one), wheel-side Coulomb friction,
# the winding temperature model. Effort = PC_EFF_PER_A (the MODEL's eta K_t) x measured current.
PLANT = Layout('PC_', (
    ('PC_PHI_S', 4, 'sum mode (v, i_r + i_l): ZOH state matrix (2x2, row-major)'),
    ('PC_GAM_S', 4, 'sum mode: ZOH input matrix (2x2: voltage, force)'),
    ('PC_PHI_D', 4, 'difference mode (w, i_r - i_l): ZOH state matrix (2x2)'),
    ('PC_GAM_D', 4, 'difference mode: ZOH input matrix (2x2: voltage, moment)'),
    ('PC_R', 1, 'wheel radius (m)'),
    ('PC_SEP', 1, 'wheel separation (m)'),
    ('PC_M', 1, 'mass with the payload (kg)'),
    ('PC_D', 1, 'CoM offset d (m)'),
    ('PC_VSUP', 1, 'supply voltage (V)'),
    ('PC_ILIM', 1, 'driver current limit (A), 0 = none'),
    ('PC_RES', 1, 'armature resistance R_a (ohm)'),
    ('PC_EMF', 1, 'back-emf per wheel speed, eta K_b (V s/rad)'),
    ('PC_KT', 1, 'wheel torque per ampere, eta K_t (N m/A)'),
    ('PC_H', 1, 'control period (s)'),
    ('PC_CPR', 1, 'encoder counts per wheel turn, 0 = ideal'),
    ('PC_MEFF', 1, 'effective mass with the reflected rotor (kg)'),
    ('PC_JEFF', 1, 'effective inertia with the reflected rotor (kg m^2)'),
    ('PC_VISC', 1, 'viscous friction of the rotor at the wheel, eta^2 b_m (N m s/rad)'),
    ('PC_INV_R', 1, '1/r: the loop is latency-bound, multiplications beat divisions'),
    ('PC_VEL_METHOD', 1, 'encoder speed method (model.encoder)'),
    ('PC_TIMER_RES', 1, 'edge timer resolution (s)'),
    ('PC_Q', 1, '2 pi / counts_per_rev'),
    ('PC_INV_Q', 1, 'its inverse'),
    ('PC_INV_TIMER_RES', 1, '1 / timer resolution'),
    ('PC_GENERAL', 1, '1: the general path (a plant that is not the model)'),
    ('PC_INV_R_L', 1, '1 / radius of the left wheel'),
    ('PC_PHI4', 16, 'general path: ZOH state matrix of (v, w, i_r, i_l) (4x4, row-major)'),
    ('PC_GAM4', 16, 'general path: ZOH input matrix of (e_r, e_l, force, moment) (4x4)'),
    ('PC_COUL_R', 1, 'wheel-side Coulomb friction torque, right (N m)'),
    ('PC_COUL_L', 1, 'wheel-side Coulomb friction torque, left (N m)'),
    ('PC_INV_COUL_W', 1, '1 / the Coulomb smoothing speed'),
    ('PC_THERM', 1, '1: the winding temperature model is on'),
    ('PC_TH_DECAY', 1, "temperature rise's factor per period"),
    ('PC_TH_RTH', 1, 'thermal resistance R_th (K/W)'),
    ('PC_TH_ALPHA', 1, "resistance's temperature coefficient (1/K)"),
    ('PC_RES0_R', 1, 'cold resistance, right (ohm)'),
    ('PC_RES0_L', 1, 'cold resistance, left (ohm)'),
    ('PC_EFF_PER_A', 1, "effort per measured ampere (the MODEL's eta K_t)"),
    ('PC_SENSOR', 1, '1: the current sensor adds offset and seeded noise'),
    ('PC_I_OFFSET', 1, 'current sensor offset (A)'),
    ('PC_I_NOISE', 1, 'current sensor noise std (A)'),
    ('PC_NOISE_SEED', 1, "the sensor noise's seed"),
    ('PC_INV_H', 1, '1 / control period'),
    ('PC_R_MODEL', 1, "the MODEL's wheel radius (odometry and measured v, w use it, not the plant's)"),
    ('PC_SEP_MODEL', 1, "the MODEL's wheel separation"),
    ('PC_K_L_MODEL', 1, "the MODEL's left wheel radius multiplier"),
    ('PC_K_R_MODEL', 1, "the MODEL's right wheel radius multiplier"),
))
# Measurement vector a motor driver reports.
MEASUREMENT = Layout('MEAS_', (
    ('MEAS_POS_L', 1, 'left encoder position (rad)'),
    ('MEAS_POS_R', 1, 'right encoder position (rad)'),
    ('MEAS_VEL_L', 1, 'left wheel speed (rad/s)'),
    ('MEAS_VEL_R', 1, 'right wheel speed (rad/s)'),
    ('MEAS_EFF_L', 1, 'left effort (N m)'),
    ('MEAS_EFF_R', 1, 'right effort (N m)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
PC_PHI_S = 0  # 4 slots: sum mode (v, i_r + i_l): ZOH state matrix (2x2, row-major)
PC_GAM_S = 4  # 4 slots: sum mode: ZOH input matrix (2x2: voltage, force)
PC_PHI_D = 8  # 4 slots: difference mode (w, i_r - i_l): ZOH state matrix (2x2)
PC_GAM_D = 12  # 4 slots: difference mode: ZOH input matrix (2x2: voltage, moment)
PC_R = 16  # 1 slot: wheel radius (m)
PC_SEP = 17  # 1 slot: wheel separation (m)
PC_M = 18  # 1 slot: mass with the payload (kg)
PC_D = 19  # 1 slot: CoM offset d (m)
PC_VSUP = 20  # 1 slot: supply voltage (V)
PC_ILIM = 21  # 1 slot: driver current limit (A), 0 = none
PC_RES = 22  # 1 slot: armature resistance R_a (ohm)
PC_EMF = 23  # 1 slot: back-emf per wheel speed, eta K_b (V s/rad)
PC_KT = 24  # 1 slot: wheel torque per ampere, eta K_t (N m/A)
PC_H = 25  # 1 slot: control period (s)
PC_CPR = 26  # 1 slot: encoder counts per wheel turn, 0 = ideal
PC_MEFF = 27  # 1 slot: effective mass with the reflected rotor (kg)
PC_JEFF = 28  # 1 slot: effective inertia with the reflected rotor (kg m^2)
PC_VISC = 29  # 1 slot: viscous friction of the rotor at the wheel, eta^2 b_m (N m s/rad)
PC_INV_R = 30  # 1 slot: 1/r: the loop is latency-bound, multiplications beat divisions
PC_VEL_METHOD = 31  # 1 slot: encoder speed method (model.encoder)
PC_TIMER_RES = 32  # 1 slot: edge timer resolution (s)
PC_Q = 33  # 1 slot: 2 pi / counts_per_rev
PC_INV_Q = 34  # 1 slot: its inverse
PC_INV_TIMER_RES = 35  # 1 slot: 1 / timer resolution
PC_GENERAL = 36  # 1 slot: 1: the general path (a plant that is not the model)
PC_INV_R_L = 37  # 1 slot: 1 / radius of the left wheel
PC_PHI4 = 38  # 16 slots: general path: ZOH state matrix of (v, w, i_r, i_l) (4x4, row-major)
PC_GAM4 = 54  # 16 slots: general path: ZOH input matrix of (e_r, e_l, force, moment) (4x4)
PC_COUL_R = 70  # 1 slot: wheel-side Coulomb friction torque, right (N m)
PC_COUL_L = 71  # 1 slot: wheel-side Coulomb friction torque, left (N m)
PC_INV_COUL_W = 72  # 1 slot: 1 / the Coulomb smoothing speed
PC_THERM = 73  # 1 slot: 1: the winding temperature model is on
PC_TH_DECAY = 74  # 1 slot: temperature rise's factor per period
PC_TH_RTH = 75  # 1 slot: thermal resistance R_th (K/W)
PC_TH_ALPHA = 76  # 1 slot: resistance's temperature coefficient (1/K)
PC_RES0_R = 77  # 1 slot: cold resistance, right (ohm)
PC_RES0_L = 78  # 1 slot: cold resistance, left (ohm)
PC_EFF_PER_A = 79  # 1 slot: effort per measured ampere (the MODEL's eta K_t)
PC_SENSOR = 80  # 1 slot: 1: the current sensor adds offset and seeded noise
PC_I_OFFSET = 81  # 1 slot: current sensor offset (A)
PC_I_NOISE = 82  # 1 slot: current sensor noise std (A)
PC_NOISE_SEED = 83  # 1 slot: the sensor noise's seed
PC_INV_H = 84  # 1 slot: 1 / control period
PC_R_MODEL = 85  # 1 slot: the MODEL's wheel radius (odometry and measured v, w use it, not the plant's)
PC_SEP_MODEL = 86  # 1 slot: the MODEL's wheel separation
PC_K_L_MODEL = 87  # 1 slot: the MODEL's left wheel radius multiplier
PC_K_R_MODEL = 88  # 1 slot: the MODEL's right wheel radius multiplier
PC_SIZE = 89
MEAS_POS_L = 0  # 1 slot: left encoder position (rad)
MEAS_POS_R = 1  # 1 slot: right encoder position (rad)
MEAS_VEL_L = 2  # 1 slot: left wheel speed (rad/s)
MEAS_VEL_R = 3  # 1 slot: right wheel speed (rad/s)
MEAS_EFF_L = 4  # 1 slot: left effort (N m)
MEAS_EFF_R = 5  # 1 slot: right effort (N m)
MEAS_SIZE = 6
# --- end of generated ---
COULOMB_SMOOTH_RAD_S = 0.1  # Coulomb friction is tau_c tanh(w / this): smooth through standstill


@inline_kernel
def clamp(value: float, low: float, high: float) -> float:
    """Clamp value into [low, high]."""
    return min(max(value, low), high)


@inline_kernel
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


@inline_kernel
def wheel_speeds(v: float, w: float, pc: np.ndarray) -> tuple[float, float]:
    """Wheel angular speeds (right, left) from body velocities, eq. (7)."""
    sep = pc[PC_SEP]
    return (v + 0.5 * sep * w) * pc[PC_INV_R], (v - 0.5 * sep * w) * pc[PC_INV_R_L]


@inline_kernel
def _mode_step(p: np.ndarray, base: int, gam: int, a: float, b: float, e_in: float, f_in: float) -> tuple[float, float]:
    """One exact ZOH step of a 2-state mode: [a, b]' = Phi [a, b] + Gamma [e_in, f_in]."""
    a1 = p[base] * a + p[base + 1] * b + p[gam] * e_in + p[gam + 1] * f_in
    b1 = p[base + 2] * a + p[base + 3] * b + p[gam + 2] * e_in + p[gam + 3] * f_in
    return a1, b1


@inline_kernel
def _row4(pc: np.ndarray, row: int, v: float, w: float, i_r: float, i_l: float, e_r: float, e_l: float,
          f_in: float, m_in: float) -> float:
    """Row `row` of the general plant's ZOH step: (Phi4 x + Gamma4 u)[row]."""
    p = PC_PHI4 + 4 * row
    g = PC_GAM4 + 4 * row
    return (pc[p] * v + pc[p + 1] * w + pc[p + 2] * i_r + pc[p + 3] * i_l
            + pc[g] * e_r + pc[g + 1] * e_l + pc[g + 2] * f_in + pc[g + 3] * m_in)


@inline_kernel
def _step4(pc: np.ndarray, v: float, w: float, i_r: float, i_l: float, e_r: float, e_l: float, f_in: float,
           m_in: float) -> tuple[float, float, float, float]:
    """One exact ZOH step of the general plant: x' = Phi4 x + Gamma4 u, x = (v, w, i_r, i_l), u = (e_r, e_l, F, M)."""
    return (_row4(pc, 0, v, w, i_r, i_l, e_r, e_l, f_in, m_in), _row4(pc, 1, v, w, i_r, i_l, e_r, e_l, f_in, m_in),
            _row4(pc, 2, v, w, i_r, i_l, e_r, e_l, f_in, m_in), _row4(pc, 3, v, w, i_r, i_l, e_r, e_l, f_in, m_in))


@inline_kernel
def coulomb(wheel_speed_rad_s: float, amplitude_nm: float, pc: np.ndarray) -> float:
    """Coulomb friction torque at a wheel, opposing its speed, smooth through standstill."""
    if amplitude_nm == 0.0:
        return 0.0
    return -amplitude_nm * math.tanh(wheel_speed_rad_s * pc[PC_INV_COUL_W])


@inline_kernel
def thermal_step(rise_k: float, i0: float, i1: float, res0_ohm: float, pc: np.ndarray) -> float:
    """Winding temperature rise after one period: exact first order, driven by the mean i^2 R(T)."""
    power = res0_ohm * (1.0 + pc[PC_TH_ALPHA] * rise_k) * 0.5 * (i0 * i0 + i1 * i1)
    decay = pc[PC_TH_DECAY]
    return decay * rise_k + (1.0 - decay) * pc[PC_TH_RTH] * power


@inline_kernel
def _forces(v: float, w: float, dist_r: float, dist_l: float, pc: np.ndarray) -> tuple[float, float]:
    """General plant: force and moment of the Coriolis terms, disturbances and Coulomb friction."""
    inv_rr, inv_rl, half_sep = pc[PC_INV_R], pc[PC_INV_R_L], 0.5 * pc[PC_SEP]
    md = pc[PC_M] * pc[PC_D]
    tq_r = dist_r + coulomb((v + half_sep * w) * inv_rr, pc[PC_COUL_R], pc)
    tq_l = dist_l + coulomb((v - half_sep * w) * inv_rl, pc[PC_COUL_L], pc)
    return -md * w * w + tq_r * inv_rr + tq_l * inv_rl, md * v * w + half_sep * (tq_r * inv_rr - tq_l * inv_rl)


@inline_kernel
def plant_step_general(state: np.ndarray, e_r: float, e_l: float, dist_r: float, dist_l: float,
                       pc: np.ndarray) -> None:
    """`plant_step` of a plant that is not the model: per-wheel constants, Coulomb friction, warming windings.

    The linear part is exact (4-state ZOH); Coriolis, Coulomb and the resistance's rise over R_a (as a
    voltage drop dR i) are averaged over the step by a predictor-corrector, as in the nominal path.
    """
    h, inv_rr, inv_rl, half_sep = pc[PC_H], pc[PC_INV_R], pc[PC_INV_R_L], 0.5 * pc[PC_SEP]
    x, y, yaw, v, w = state[ST_X], state[ST_Y], state[ST_YAW], state[ST_V], state[ST_W]
    i_r, i_l = state[ST_I_R], state[ST_I_L]
    therm = pc[PC_THERM] != 0.0
    dr_r = pc[PC_RES0_R] * pc[PC_TH_ALPHA] * state[ST_TEMP_R] if therm else 0.0
    dr_l = pc[PC_RES0_L] * pc[PC_TH_ALPHA] * state[ST_TEMP_L] if therm else 0.0
    f0, m0 = _forces(v, w, dist_r, dist_l, pc)
    v1, w1, ir1, il1 = _step4(pc, v, w, i_r, i_l, e_r - dr_r * i_r, e_l - dr_l * i_l, f0, m0)
    f1, m1 = _forces(v1, w1, dist_r, dist_l, pc)
    v1, w1, ir1, il1 = _step4(pc, v, w, i_r, i_l, e_r - dr_r * 0.5 * (i_r + ir1), e_l - dr_l * 0.5 * (i_l + il1),
                              0.5 * (f0 + f1), 0.5 * (m0 + m1))
    yaw1 = yaw + 0.5 * h * (w + w1)
    yaw_mid = 0.5 * (yaw + yaw1)
    v_avg = 0.5 * (v + v1)
    w_avg = 0.5 * (w + w1)
    state[ST_X] = x + h * v_avg * math.cos(yaw_mid)
    state[ST_Y] = y + h * v_avg * math.sin(yaw_mid)
    state[ST_YAW] = yaw1
    state[ST_V] = v1
    state[ST_W] = w1
    if therm:
        state[ST_TEMP_R] = thermal_step(state[ST_TEMP_R], i_r, ir1, pc[PC_RES0_R], pc)
        state[ST_TEMP_L] = thermal_step(state[ST_TEMP_L], i_l, il1, pc[PC_RES0_L], pc)
    state[ST_I_R] = ir1
    state[ST_I_L] = il1
    state[ST_TH_R] += h * (v_avg + half_sep * w_avg) * inv_rr
    state[ST_TH_L] += h * (v_avg - half_sep * w_avg) * inv_rl


@inline_kernel
def plant_step(state: np.ndarray, e_r: float, e_l: float, dist_r: float, dist_l: float, pc: np.ndarray) -> None:
    """Advance `state` in place by one control period with applied voltages and disturbance torques."""
    if pc[PC_GENERAL] != 0.0:
        plant_step_general(state, e_r, e_l, dist_r, dist_l, pc)
        return
    h, inv_r, sep = pc[PC_H], pc[PC_INV_R], pc[PC_SEP]
    md = pc[PC_M] * pc[PC_D]
    x, y, yaw, v, w = state[ST_X], state[ST_Y], state[ST_YAW], state[ST_V], state[ST_W]
    i_r, i_l = state[ST_I_R], state[ST_I_L]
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
    state[ST_X] = x + h * v_avg * math.cos(yaw_mid)  # eq. (6)
    state[ST_Y] = y + h * v_avg * math.sin(yaw_mid)
    state[ST_YAW] = yaw1
    state[ST_V] = v1
    state[ST_W] = w1
    state[ST_I_R] = 0.5 * (is1 + id1)
    state[ST_I_L] = 0.5 * (is1 - id1)
    w_avg = 0.5 * (w + w1)
    state[ST_TH_R] += h * (v_avg + 0.5 * sep * w_avg) * inv_r
    state[ST_TH_L] += h * (v_avg - 0.5 * sep * w_avg) * inv_r


@inline_kernel
def quantise(angle_rad: float, counts_per_rev: float) -> float:
    """Encoder reading of a wheel angle: whole counts (ideal when counts_per_rev is 0)."""
    if counts_per_rev <= 0.0:
        return angle_rad
    step = 2.0 * math.pi / counts_per_rev
    return math.floor(angle_rad / step) * step


@inline_kernel
def _hash32(x: int) -> int:
    """A 32-bit integer hash (lowbias32): counter-based noise, the same in every process and thread."""
    x = (x ^ (x >> 16)) & 0xFFFFFFFF
    x = (x * 0x7FEB352D) & 0xFFFFFFFF
    x = (x ^ (x >> 15)) & 0xFFFFFFFF
    x = (x * 0x846CA68B) & 0xFFFFFFFF
    return (x ^ (x >> 16)) & 0xFFFFFFFF


@inline_kernel
def sensor_noise(seed: float, step: int, wheel: int) -> float:
    """Standard normal sample of a current sensor at `step`, wheel 0 (left) or 1 (right): a pure function."""
    key = _hash32((int(seed) & 0xFFFFFFFF) ^ _hash32((2 * step + wheel) & 0xFFFFFFFF))
    u1 = (_hash32(key ^ 0x68E31DA4) + 0.5) * (1.0 / 4294967296.0)
    u2 = (_hash32(key ^ 0x1B56C4E9) + 0.5) * (1.0 / 4294967296.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@inline_kernel
def efforts(i_l: float, i_r: float, step: int, pc: np.ndarray) -> tuple[float, float]:
    """(left, right) effort as a driver reports it: the model's eta K_t x the measured current of `step`."""
    k_eff = pc[PC_EFF_PER_A]
    if pc[PC_SENSOR] == 0.0:
        return k_eff * i_l, k_eff * i_r
    off, std, seed = pc[PC_I_OFFSET], pc[PC_I_NOISE], pc[PC_NOISE_SEED]
    noise_l = std * sensor_noise(seed, step, 0) if std > 0.0 else 0.0
    noise_r = std * sensor_noise(seed, step, 1) if std > 0.0 else 0.0
    return k_eff * (i_l + off + noise_l), k_eff * (i_r + off + noise_r)


@inline_kernel
def measure(state: np.ndarray, meas: np.ndarray, ds: np.ndarray, pc: np.ndarray, t0_s: float) -> None:
    """Update `meas` (left, right order, as joint_states) after the period [t0, t0 + h] of the plant.

    Position is the encoder reading and velocity the driver's estimate from the counts
    (model.encoder; `ds` is the driver state), or both exact for ideal encoders (counts_per_rev 0);
    effort is the model's eta*K_t times the measured current (N m, `efforts`).
    """
    cpr = pc[PC_CPR]
    if cpr > 0.0:
        h, method, res = pc[PC_H], pc[PC_VEL_METHOD], pc[PC_TIMER_RES]
        q, inv_q, inv_res = pc[PC_Q], pc[PC_INV_Q], pc[PC_INV_TIMER_RES]
        pos_l, vel_l = encoder_step(ds, DS_LEFT, state[ST_TH_L], t0_s, h, q, inv_q, method, res, inv_res)
        pos_r, vel_r = encoder_step(ds, DS_RIGHT, state[ST_TH_R], t0_s, h, q, inv_q, method, res, inv_res)
        meas[MEAS_POS_L], meas[MEAS_VEL_L] = pos_l, vel_l
        meas[MEAS_POS_R], meas[MEAS_VEL_R] = pos_r, vel_r
    else:
        w_r, w_l = wheel_speeds(state[ST_V], state[ST_W], pc)
        meas[MEAS_VEL_L] = w_l
        meas[MEAS_VEL_R] = w_r
        meas[MEAS_POS_L] = state[ST_TH_L]
        meas[MEAS_POS_R] = state[ST_TH_R]
    meas[MEAS_EFF_L], meas[MEAS_EFF_R] = efforts(state[ST_I_L], state[ST_I_R], int(t0_s * pc[PC_INV_H] + 0.5) + 1, pc)
