"""Continuous-time plant: the reference the discrete plant is checked against (and python-control uses)."""

from __future__ import annotations

import dataclasses

import numpy as np

from evarobot_lowlevel.model.params import (
    MotorParams,
    PayloadParams,
    RobotParams,
    mass_properties,
    reflected_rotor,
)
from evarobot_lowlevel.state_layouts import Layout

# State vector shared by the continuous model, the discrete plant and the simulators; the general plant
# (model.plant_params) carries its windings' temperature rise after the model's nine.
STATE = Layout('ST_', (
    ('ST_X', 1, 'x of P (m)'),
    ('ST_Y', 1, 'y of P (m)'),
    ('ST_YAW', 1, 'heading (rad)'),
    ('ST_V', 1, 'forward speed (m/s)'),
    ('ST_W', 1, 'yaw rate (rad/s)'),
    ('ST_I_R', 1, 'armature current, right (A)'),
    ('ST_I_L', 1, 'armature current, left (A)'),
    ('ST_TH_R', 1, 'wheel angle, right (rad)'),
    ('ST_TH_L', 1, 'wheel angle, left (rad)'),
    ('ST_TEMP_R', 1, 'general plant: winding temperature rise, right (K)'),
    ('ST_TEMP_L', 1, 'general plant: winding temperature rise, left (K)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
ST_X = 0  # 1 slot: x of P (m)
ST_Y = 1  # 1 slot: y of P (m)
ST_YAW = 2  # 1 slot: heading (rad)
ST_V = 3  # 1 slot: forward speed (m/s)
ST_W = 4  # 1 slot: yaw rate (rad/s)
ST_I_R = 5  # 1 slot: armature current, right (A)
ST_I_L = 6  # 1 slot: armature current, left (A)
ST_TH_R = 7  # 1 slot: wheel angle, right (rad)
ST_TH_L = 8  # 1 slot: wheel angle, left (rad)
ST_TEMP_R = 9  # 1 slot: general plant: winding temperature rise, right (K)
ST_TEMP_L = 10  # 1 slot: general plant: winding temperature rise, left (K)
ST_SIZE = 11
# --- end of generated ---
X, Y, YAW, V, W, I_R, I_L, TH_R, TH_L = ST_X, ST_Y, ST_YAW, ST_V, ST_W, ST_I_R, ST_I_L, ST_TH_R, ST_TH_L
STATE_SIZE = ST_TEMP_R  # the model's state; the temperatures are the general plant's


@dataclasses.dataclass(frozen=True)
class BodyConstants:
    """Constants of the coupled motor + body equations, derived once from the parameter sets."""

    r: float
    sep: float
    mass_kg: float
    d_m: float
    mass_eff_kg: float
    inertia_eff_kg_m2: float
    wheel_viscous: float
    torque_per_a: float
    emf_per_rad_s: float
    resistance_ohm: float
    inductance_h: float

    @classmethod
    def build(cls, motor: MotorParams, robot: RobotParams, payload: PayloadParams) -> BodyConstants:
        """Derive from motor, robot and payload parameters (docs/model.md: reflected rotor)."""
        props = mass_properties(robot, payload)
        extra_m, extra_j = reflected_rotor(motor, robot)
        eta = motor.gear_ratio
        return cls(
            r=robot.wheel_radius_m,
            sep=robot.wheel_separation_m,
            mass_kg=props.mass_kg,
            d_m=props.d_m,
            mass_eff_kg=props.mass_kg + extra_m,
            inertia_eff_kg_m2=props.inertia_p_kg_m2 + extra_j,
            wheel_viscous=eta**2 * motor.viscous_friction_nm_s_per_rad,
            torque_per_a=eta * motor.torque_constant_nm_per_a,
            emf_per_rad_s=eta * motor.back_emf_constant_v_s_per_rad,
            resistance_ohm=motor.resistance_ohm,
            inductance_h=motor.inductance_h,
        )


def derivatives(
    state: np.ndarray, voltage_v: tuple[float, float], disturbance_nm: tuple[float, float], c: BodyConstants
) -> np.ndarray:
    """d(state)/dt for applied armature voltages (right, left) and wheel disturbance torques (right, left)."""
    _, _, yaw, v, w, i_r, i_l, _, _ = state
    e_r, e_l = voltage_v
    dist_r, dist_l = disturbance_nm
    r, sep = c.r, c.sep
    w_r = (v + sep * w / 2.0) / r  # eq. (7)
    w_l = (v - sep * w / 2.0) / r
    # Wheel torque before the rotor's own inertia: eta*K_t*i - eta^2*b_m*w + disturbance (docs/model.md).
    tau_r = c.torque_per_a * i_r - c.wheel_viscous * w_r + dist_r
    tau_l = c.torque_per_a * i_l - c.wheel_viscous * w_l + dist_l
    m, d = c.mass_kg, c.d_m
    dv = (-m * d * w * w + (tau_r + tau_l) / r) / c.mass_eff_kg  # eq. (24a), rotor reflected
    dw = (m * d * v * w + sep * (tau_r - tau_l) / (2.0 * r)) / c.inertia_eff_kg_m2  # eq. (24b)
    di_r = (e_r - c.resistance_ohm * i_r - c.emf_per_rad_s * w_r) / c.inductance_h  # eq. (1)
    di_l = (e_l - c.resistance_ohm * i_l - c.emf_per_rad_s * w_l) / c.inductance_h
    return np.array([v * np.cos(yaw), v * np.sin(yaw), w, dv, dw, di_r, di_l, w_r, w_l])


def steady_state_currents(v: float, w: float, c: BodyConstants) -> tuple[float, float]:
    """Armature currents (right, left) that hold constant v and w without disturbance."""
    r, sep = c.r, c.sep
    w_r = (v + sep * w / 2.0) / r
    w_l = (v - sep * w / 2.0) / r
    # Force and torque balance: sum of tau = r*m*d*w^2, difference = 2*r*(-m*d*v*w)/sep.
    sum_tau = r * c.mass_kg * c.d_m * w * w
    diff_tau = -2.0 * r * c.mass_kg * c.d_m * v * w / sep
    tau_r = (sum_tau + diff_tau) / 2.0 + c.wheel_viscous * w_r
    tau_l = (sum_tau - diff_tau) / 2.0 + c.wheel_viscous * w_l
    return tau_r / c.torque_per_a, tau_l / c.torque_per_a


def steady_state_voltages(v: float, w: float, c: BodyConstants) -> tuple[float, float]:
    """Armature voltages (right, left) that hold constant v and w without disturbance."""
    i_r, i_l = steady_state_currents(v, w, c)
    w_r = (v + c.sep * w / 2.0) / c.r
    w_l = (v - c.sep * w / 2.0) / c.r
    return (
        c.resistance_ohm * i_r + c.emf_per_rad_s * w_r,
        c.resistance_ohm * i_l + c.emf_per_rad_s * w_l,
    )
