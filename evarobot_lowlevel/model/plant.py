"""Discrete plant: parameters to the kernel's constant vector, and a streaming wrapper."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.model import kernels as k
from evarobot_lowlevel.model.disturbance import DisturbanceSource
from evarobot_lowlevel.model.encoder import METHOD_CODES, initial_driver_state
from evarobot_lowlevel.model.dynamics import (
    ST_I_L, ST_I_R, ST_SIZE, ST_TEMP_L, ST_TEMP_R, ST_TH_L, ST_TH_R, ST_V, ST_W,
    STATE_SIZE,
    BodyConstants,
    steady_state_currents,
)
from evarobot_lowlevel.model.params import (
    DisturbanceParams,
    EncoderParams,
    MassProperties,
    MotorParams,
    PayloadParams,
    RobotParams,
    mass_properties,
)
from evarobot_lowlevel.model.plant_params import PlantMismatch, WheelTruth


def _expm(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Matrix exponential by scaling and squaring with a Taylor series (small matrices, no scipy)."""
    norm = float(np.abs(a).sum(axis=1).max())
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = a / 2.0**squarings
    term = np.eye(a.shape[0])
    total = term.copy()
    for n in range(1, 20):
        term = term @ scaled / n
        total = total + term
    for _ in range(squarings):
        total = total @ total
    return total


def _zoh(a: NDArray[np.float64], b: NDArray[np.float64], h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Phi, Gamma) of dx/dt = A x + B u over h."""
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = a * h
    aug[:n, n:] = b * h
    e = _expm(aug)
    return e[:n, :n], e[:n, n:]


@dataclasses.dataclass(frozen=True)
class PlantParams:
    """Everything the plant needs, one validated set per component."""

    motor: MotorParams = MotorParams()
    robot: RobotParams = RobotParams()
    payload: PayloadParams = PayloadParams()
    disturbance: DisturbanceParams = DisturbanceParams()
    encoder: EncoderParams = EncoderParams()
    period_s: float = 0.001
    mismatch: PlantMismatch = PlantMismatch()  # how the plant differs from motor / robot (model.plant_params)

    def body(self) -> BodyConstants:
        """Constants of the coupled equations of the MODEL (motor, robot) for the current payload."""
        return BodyConstants.build(self.motor, self.robot, self.payload)

    @property
    def nominal(self) -> bool:
        """True when the plant's dynamics are the model's with two equal wheels (the kernel's nominal path)."""
        equal_wheels = self.robot.left_wheel_radius_multiplier == self.robot.right_wheel_radius_multiplier == 1.0
        return self.mismatch.dynamics_nominal() and equal_wheels

    def wheels(self) -> tuple[WheelTruth, WheelTruth]:
        """(right, left) plant wheels, every value resolved."""
        return self.mismatch.wheels(self.motor, self.robot)

    def mass_properties(self) -> MassProperties:
        """True m, CoM and J_t about P."""
        return mass_properties(self.robot, self.payload)


def plant_constants(params: PlantParams) -> NDArray[np.float64]:
    """Constant vector of the discrete plant kernel (layout in model.kernels)."""
    c = params.body()
    h = params.period_s
    r, sep, la = c.r, c.sep, c.inductance_h
    a_s = np.array(
        [
            [-2.0 * c.wheel_viscous / (r * r * c.mass_eff_kg), c.torque_per_a / (r * c.mass_eff_kg)],
            [-2.0 * c.emf_per_rad_s / (r * la), -c.resistance_ohm / la],
        ]
    )
    b_s = np.array([[0.0, 1.0 / c.mass_eff_kg], [1.0 / la, 0.0]])
    j = c.inertia_eff_kg_m2
    a_d = np.array(
        [
            [-c.wheel_viscous * sep * sep / (2.0 * r * r * j), sep * c.torque_per_a / (2.0 * r * j)],
            [-c.emf_per_rad_s * sep / (r * la), -c.resistance_ohm / la],
        ]
    )
    b_d = np.array([[0.0, 1.0 / j], [1.0 / la, 0.0]])
    phi_s, gam_s = _zoh(a_s, b_s, h)
    phi_d, gam_d = _zoh(a_d, b_d, h)
    pc = np.zeros(k.PC_SIZE)
    pc[k.PC_PHI_S : k.PC_PHI_S + 4] = phi_s.ravel()
    pc[k.PC_GAM_S : k.PC_GAM_S + 4] = gam_s.ravel()
    pc[k.PC_PHI_D : k.PC_PHI_D + 4] = phi_d.ravel()
    pc[k.PC_GAM_D : k.PC_GAM_D + 4] = gam_d.ravel()
    pc[k.PC_R], pc[k.PC_SEP], pc[k.PC_M], pc[k.PC_D] = r, sep, c.mass_kg, c.d_m
    pc[k.PC_VSUP] = params.motor.supply_voltage_v
    pc[k.PC_ILIM] = params.motor.current_limit_a
    pc[k.PC_RES], pc[k.PC_EMF], pc[k.PC_KT] = c.resistance_ohm, c.emf_per_rad_s, c.torque_per_a
    pc[k.PC_H] = h
    pc[k.PC_CPR] = params.encoder.counts_per_rev
    pc[k.PC_MEFF], pc[k.PC_JEFF], pc[k.PC_VISC] = c.mass_eff_kg, j, c.wheel_viscous
    pc[k.PC_INV_R] = 1.0 / r
    pc[k.PC_VEL_METHOD] = METHOD_CODES[params.encoder.velocity_method]
    pc[k.PC_TIMER_RES] = params.encoder.edge_timer_resolution_s
    cpr = params.encoder.counts_per_rev
    pc[k.PC_Q] = 2.0 * np.pi / cpr if cpr > 0 else 0.0
    pc[k.PC_INV_Q] = cpr / (2.0 * np.pi)
    res = params.encoder.edge_timer_resolution_s
    pc[k.PC_INV_TIMER_RES] = 1.0 / res if res > 0 else 0.0
    pc[k.PC_INV_R_L] = pc[k.PC_INV_R]
    pc[k.PC_R_MODEL], pc[k.PC_SEP_MODEL] = r, sep
    pc[k.PC_K_L_MODEL] = params.robot.left_wheel_radius_multiplier
    pc[k.PC_K_R_MODEL] = params.robot.right_wheel_radius_multiplier
    pc[k.PC_INV_H] = 1.0 / h
    pc[k.PC_INV_COUL_W] = 1.0 / k.COULOMB_SMOOTH_RAD_S
    pc[k.PC_EFF_PER_A] = c.torque_per_a  # the model's eta K_t: what the driver multiplies its current by
    sensor = params.mismatch.current_sensor
    if not params.mismatch.sensor_nominal():
        pc[k.PC_SENSOR] = 1.0
        pc[k.PC_I_OFFSET], pc[k.PC_I_NOISE] = sensor.offset_a, sensor.noise_std_a
        pc[k.PC_NOISE_SEED] = (params.disturbance.seed * 2654435761 + 0x5EED) % 2**32
    if not params.nominal:
        _general_constants(params, pc)
    return pc


def general_matrices(params: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (A, B) of the general plant: x = (v, w, i_r, i_l), u = (e_r, e_l, force N, moment N m).

    Wheel speeds are G (v, w) with G = [[1/r_r, L/(2 r_r)], [1/r_l, -L/(2 r_l)]]; wheel torques tau act on
    the body as G' tau; each rotor adds eta^2 J_m (G' G) to the mass matrix (docs/plant_mismatch.md).
    """
    right, left = params.wheels()
    sep = params.mismatch.separation_m(params.robot)
    props = params.mass_properties()
    g = np.array([[1.0 / right.radius_m, 0.5 * sep / right.radius_m],
                  [1.0 / left.radius_m, -0.5 * sep / left.radius_m]])
    mass = np.diag([props.mass_kg, props.inertia_p_kg_m2]) + g.T @ np.diag(
        [right.wheel_rotor_inertia, left.wheel_rotor_inertia]) @ g
    m_inv = np.linalg.inv(mass)
    inv_l = np.diag([1.0 / right.inductance_h, 1.0 / left.inductance_h])
    a = np.zeros((4, 4))
    a[:2, :2] = -m_inv @ g.T @ np.diag([right.wheel_viscous, left.wheel_viscous]) @ g
    a[:2, 2:] = m_inv @ g.T @ np.diag([right.torque_per_a, left.torque_per_a])
    a[2:, :2] = -inv_l @ np.diag([right.emf_per_rad_s, left.emf_per_rad_s]) @ g
    a[2:, 2:] = -inv_l @ np.diag([right.resistance_ohm, left.resistance_ohm])
    b = np.zeros((4, 4))
    b[:2, 2:] = m_inv
    b[2:, :2] = inv_l
    return a, b


def _general_constants(params: PlantParams, pc: NDArray[np.float64]) -> None:
    """Fill the general path's constants (model.kernels PC_GENERAL ...) of a plant that is not the model."""
    right, left = params.wheels()
    phi, gam = _zoh(*general_matrices(params), params.period_s)
    pc[k.PC_GENERAL] = 1.0
    pc[k.PC_PHI4 : k.PC_PHI4 + 16] = phi.ravel()
    pc[k.PC_GAM4 : k.PC_GAM4 + 16] = gam.ravel()
    pc[k.PC_R] = right.radius_m
    pc[k.PC_SEP] = params.mismatch.separation_m(params.robot)
    pc[k.PC_INV_R], pc[k.PC_INV_R_L] = 1.0 / right.radius_m, 1.0 / left.radius_m
    # The driver's current limit (applied_voltage) uses the mean of the two motors.
    pc[k.PC_RES] = 0.5 * (right.resistance_ohm + left.resistance_ohm)
    pc[k.PC_EMF] = 0.5 * (right.emf_per_rad_s + left.emf_per_rad_s)
    pc[k.PC_COUL_R], pc[k.PC_COUL_L] = right.wheel_coulomb, left.wheel_coulomb
    th = params.mismatch.thermal
    if th.time_constant_s > 0.0:
        pc[k.PC_THERM] = 1.0
        pc[k.PC_TH_DECAY] = np.exp(-params.period_s / th.time_constant_s)
        pc[k.PC_TH_RTH], pc[k.PC_TH_ALPHA] = th.thermal_resistance_k_per_w, th.temperature_coefficient_per_k
    pc[k.PC_RES0_R], pc[k.PC_RES0_L] = right.resistance_ohm, left.resistance_ohm


def general_steady_currents(params: PlantParams, v_mps: float, w_radps: float) -> tuple[float, float]:
    """(right, left) currents that hold constant v and w in the general plant without disturbance."""
    right, left = params.wheels()
    sep = params.mismatch.separation_m(params.robot)
    props = params.mass_properties()
    md = props.mass_kg * props.d_m
    g = np.array([[1.0 / right.radius_m, 0.5 * sep / right.radius_m],
                  [1.0 / left.radius_m, -0.5 * sep / left.radius_m]])
    tau = np.linalg.solve(g.T, [md * w_radps**2, -md * v_mps * w_radps])  # G' tau balances the Coriolis terms
    speeds = g @ [v_mps, w_radps]
    out = []
    for wheel, t, ws in zip((right, left), tau, speeds):
        friction = wheel.wheel_viscous * ws - k.coulomb(float(ws), wheel.wheel_coulomb, _COULOMB_PC)
        out.append((t + friction) / wheel.torque_per_a)
    return out[0], out[1]


_COULOMB_PC = np.zeros(k.PC_SIZE)
_COULOMB_PC[k.PC_INV_COUL_W] = 1.0 / k.COULOMB_SMOOTH_RAD_S


def initial_state(
    params: PlantParams, x_m: float, y_m: float, yaw_rad: float, v_mps: float, w_radps: float
) -> NDArray[np.float64]:
    """Plant state at a pose moving steadily at (v, w): currents at their equilibrium, wheel angles 0."""
    if params.nominal:
        state = np.zeros(STATE_SIZE)
        state[:5] = x_m, y_m, yaw_rad, v_mps, w_radps
        state[ST_I_R], state[ST_I_L] = steady_state_currents(v_mps, w_radps, params.body())
        return state
    # The general plant carries its windings' temperature rise (ST_TEMP_R, ST_TEMP_L).
    state = np.zeros(ST_SIZE)
    state[:5] = x_m, y_m, yaw_rad, v_mps, w_radps
    state[ST_I_R], state[ST_I_L] = general_steady_currents(params, v_mps, w_radps)
    state[ST_TEMP_R] = state[ST_TEMP_L] = params.mismatch.thermal.initial_rise_k
    return state


def initial_measurement(state: NDArray[np.float64], pc: NDArray[np.float64]) -> tuple[np.ndarray, np.ndarray]:
    """Sensor reading and driver state at start: encoder positions, the true wheel speeds (moving
    before t=0), efforts."""
    w_r, w_l = k.wheel_speeds(state[ST_V], state[ST_W], pc)
    ds = initial_driver_state(state[ST_TH_L], state[ST_TH_R], w_l, w_r, pc[k.PC_CPR])
    meas = np.zeros(k.MEAS_SIZE)
    meas[k.MEAS_POS_L] = k.quantise(state[ST_TH_L], pc[k.PC_CPR])
    meas[k.MEAS_POS_R] = k.quantise(state[ST_TH_R], pc[k.PC_CPR])
    meas[k.MEAS_VEL_L], meas[k.MEAS_VEL_R] = w_l, w_r
    meas[k.MEAS_EFF_L], meas[k.MEAS_EFF_R] = k.efforts(state[ST_I_L], state[ST_I_R], 0, pc)
    return meas, ds


class Plant:
    """Streaming plant: hold a command for one period, step, report what the sensors see."""

    def __init__(self, params: PlantParams, state: NDArray[np.float64]) -> None:
        """Start at `state` (see initial_state)."""
        self.params = params
        self.pc = plant_constants(params)
        self.state = np.array(state, dtype=float)
        self.disturbance = DisturbanceSource(params.disturbance)
        self.step_index = 0
        self.applied_v = np.zeros(2)  # [left, right]
        self.meas, self.driver = initial_measurement(self.state, self.pc)

    @property
    def time_s(self) -> float:
        """Plant time since start."""
        return self.step_index * self.params.period_s

    def set_payload(self, payload: PayloadParams) -> None:
        """Change the payload at once (the state, including v and w, is kept)."""
        self.params = dataclasses.replace(self.params, payload=payload)
        self.pc = plant_constants(self.params)

    def step(self, left_v: float, right_v: float) -> NDArray[np.float64]:
        """Apply commanded voltages for one period; returns the applied [left, right] V."""
        w_r, w_l = k.wheel_speeds(self.state[ST_V], self.state[ST_W], self.pc)
        e_l = k.applied_voltage(left_v, w_l, self.pc)
        e_r = k.applied_voltage(right_v, w_r, self.pc)
        dist_r, dist_l = self.disturbance.at(self.time_s)
        t0 = self.time_s
        k.plant_step(self.state, e_r, e_l, dist_r, dist_l, self.pc)
        self.step_index += 1
        k.measure(self.state, self.meas, self.driver, self.pc, t0)
        self.applied_v[:] = e_l, e_r
        return self.applied_v
