"""What the estimator knows of the robot (never the payload), and its nominal-robot prior."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.estimation.params import EstimatorParams
from evarobot_lowlevel.estimation.robust.layout import (EQ_LAMBDA, EQ_PRIOR_VAR, EQ_THETA0, N_RING, RC_ACCEPT,
                                                        RC_ACCEPT_BLOCKS, RC_B, RC_BLOCK_S, RC_CAND_MAX,
                                                        RC_CAND_MIN_BLOCKS, RC_CARRY, RC_CARRY_CD, RC_CD_GAMMA,
                                                        RC_CD_THR, RC_COMMIT, RC_COMMIT_BLOCKS, RC_CURVATURE,
                                                        RC_DISCOUNT, RC_DRIFT_ACCEPT, RC_DRIFT_ACCEPT_BLOCKS,
                                                        RC_DRIFT_ALARM, RC_DRIFT_ALARM_BLOCKS, RC_DRIFT_COMMIT_BLOCKS,
                                                        RC_DRIFT_GAMMA, RC_DRIFT_K, RC_DRIFT_STD_R, RC_EARLY_GAMMA,
                                                        RC_EARLY_W, RC_EFFORT_LEAD, RC_EQ_V, RC_EQ_W, RC_FLOOR_V,
                                                        RC_FLOOR_W, RC_GAMMA, RC_H, RC_HOLDOFF, RC_NOISE_START_BLOCKS,
                                                        RC_RELOCATE_MARGIN, RC_RELOCATE_SLOTS, RC_SEED_FADE,
                                                        RC_SEED_GAMMA, RC_SIZE, RC_VOLTAGE_LAG, RING_BLOCKS)
from evarobot_lowlevel.estimation.robust.relocate import CANDIDATE_MIN_S, RELOCATE_MARGIN
from evarobot_lowlevel.model.params import MotorParams, RobotParams, reflected_rotor


@dataclasses.dataclass(frozen=True)
class EstimatorModel:
    """Known robot constants: geometry, the bare robot, the reflected rotor, the motors, the nominal
    period of its input samples (joint_states; the stamps give the actual intervals)."""

    wheel_radius_m: float
    wheel_separation_m: float
    robot_mass_kg: float
    robot_com_x_m: float
    robot_inertia_p_kg_m2: float  # bare robot about P
    extra_mass_kg: float  # 2 eta^2 J_m / r^2 (docs/model.md)
    extra_inertia_kg_m2: float  # eta^2 J_m L^2 / (2 r^2)
    wheel_viscous_nm_s_per_rad: float
    period_s: float
    torque_per_a: float = 0.0  # eta K_t at the wheel (N m / A)
    emf_per_rad_s: float = 0.0  # eta K_b at the wheel (V s / rad)
    resistance_ohm: float = 1.0  # R_a
    inductance_h: float = 0.0  # L_a: the current lags the voltage-formed torque by L_a / R_a
    left_wheel_radius_multiplier: float = 1.0  # the left wheel's radius is wheel_radius_m x this
    right_wheel_radius_multiplier: float = 1.0  # the right wheel's

    @classmethod
    def build(cls, motor: MotorParams, robot: RobotParams, period_s: float) -> EstimatorModel:
        """From the motor and robot parameter sets."""
        extra_m, extra_j = reflected_rotor(motor, robot)
        return cls(
            wheel_radius_m=robot.wheel_radius_m,
            wheel_separation_m=robot.wheel_separation_m,
            robot_mass_kg=robot.mass_kg,
            robot_com_x_m=robot.com_x_m,
            robot_inertia_p_kg_m2=robot.inertia_kg_m2 + robot.mass_kg * robot.com_x_m**2,
            extra_mass_kg=extra_m,
            extra_inertia_kg_m2=extra_j,
            wheel_viscous_nm_s_per_rad=motor.gear_ratio**2 * motor.viscous_friction_nm_s_per_rad,
            period_s=period_s,
            torque_per_a=motor.gear_ratio * motor.torque_constant_nm_per_a,
            emf_per_rad_s=motor.gear_ratio * motor.back_emf_constant_v_s_per_rad,
            resistance_ohm=motor.resistance_ohm,
            inductance_h=motor.inductance_h,
            left_wheel_radius_multiplier=robot.left_wheel_radius_multiplier,
            right_wheel_radius_multiplier=robot.right_wheel_radius_multiplier,
        )

    def torque_from_voltage(self, volts: float, wheel_speed_rad_s: float) -> float:
        """Wheel torque eta K_t i over an interval from its mean armature voltage and mean wheel speed.

        Eq. (1)-(3): L di/dt = E - R i - eta K_b w, integrated over the interval: the mean current is
        (E - eta K_b w) / R less L (i_end - i_start) / (R T). Over a block that term sums to L / R times the
        current's change, a lag of L / R (1.16 ms for the simulated motor) that the reference instruments read
        as payload: the robust estimator takes it off (`voltage_lag_s`, RC_VOLTAGE_LAG).
        """
        return self.torque_per_a * (volts - self.emf_per_rad_s * wheel_speed_rad_s) / self.resistance_ohm

    @property
    def voltage_lag_s(self) -> float:
        """L_a / R_a: how far the current lags the torque formed from the voltage (`torque_from_voltage`)."""
        return self.inductance_h / self.resistance_ohm if self.resistance_ohm > 0.0 else 0.0

    @property
    def nominal_mass_eff_kg(self) -> float:
        """Reflected mass of the robot without payload."""
        return self.robot_mass_kg + self.extra_mass_kg

    @property
    def nominal_inertia_eff_kg_m2(self) -> float:
        """Reflected inertia about P of the robot without payload."""
        return self.robot_inertia_p_kg_m2 + self.extra_inertia_kg_m2


def paper_theta0(model: EstimatorModel) -> NDArray[np.float64]:
    """Theta of eq. (26) for the robot without payload (6x2)."""
    h, r, sep = model.period_s, model.wheel_radius_m, model.wheel_separation_m
    m_eff, j_eff = model.nominal_mass_eff_kg, model.nominal_inertia_eff_kg_m2
    md = model.robot_mass_kg * -model.robot_com_x_m
    theta = np.zeros((6, 2))
    theta[0, 0] = 1.0
    theta[1, 0] = h * md / m_eff
    theta[2, 0] = h / (m_eff * r)
    theta[3, 1] = 1.0
    theta[4, 1] = h * md / j_eff
    theta[5, 1] = h * sep / (2.0 * r * j_eff)
    return theta


def effort_lead_s(motor: MotorParams, voltage_period_s: float) -> float:
    """`estimator.robust.effort_lead_s` for a driver that holds its voltage over `voltage_period_s` h and samples
    the current at each update: h (coth(x / 2) / 2 - 1 / x) with x = h R / L, about h^2 R / (12 L).

    Between updates the current relaxes as exp(-R t / L) toward its steady value (eq. 1, the wheel speed held),
    and the trapezoid rule on its samples misses that curvature: over one period the integral of i is
    h (i_k + i_k+1) / 2 + lead (i_k+1 - i_k) exactly, the trapezoid of samples taken `lead` later. 0 for a period
    of 0.
    """
    if motor.inductance_h <= 0.0 or voltage_period_s <= 0.0:
        return 0.0
    x = voltage_period_s * motor.resistance_ohm / motor.inductance_h
    if x < 1e-4:
        return voltage_period_s * x / 12.0
    return voltage_period_s * (0.5 / math.tanh(0.5 * x) - 1.0 / x)


def robust_block_s(params: EstimatorParams, model: EstimatorModel) -> float:
    """Length of the robust estimator's blocks (s): `block_s` rounded to whole sample periods."""
    return max(1, round(params.block_s / model.period_s)) * model.period_s


def robust_constants(params: EstimatorParams, model: EstimatorModel) -> NDArray[np.float64]:
    """Configuration vector of the robust kernel: block size, forgetting, change test and prior."""
    h, r, sep = model.period_s, model.wheel_radius_m, model.wheel_separation_m
    blocks = max(1, round(params.block_s / h))
    block_s = robust_block_s(params, model)
    rc = np.zeros(RC_SIZE)
    rc[RC_B] = blocks
    rc[RC_H] = h
    rc[RC_GAMMA] = np.exp(-block_s / params.memory_s)
    rc[RC_CD_GAMMA] = np.exp(-block_s / params.change_window_s)
    rc[RC_CD_THR] = params.change_threshold
    rc[RC_DISCOUNT] = params.change_discount
    rc[RC_HOLDOFF] = round(2.0 / block_s)  # 2 s for the residual statistics to settle
    rc[RC_ACCEPT] = params.change_accept
    rc[RC_COMMIT] = params.change_commit
    rc[RC_COMMIT_BLOCKS] = max(0, round(params.change_commit_s / block_s))
    rc[RC_SEED_GAMMA] = np.exp(-block_s / params.change_seed_s)
    rc[RC_SEED_FADE] = np.exp(-block_s / params.change_seed_fade_s) if params.change_seed_fade_s > 0.0 else 1.0
    rc[RC_DRIFT_GAMMA] = np.exp(-block_s / params.drift_memory_s) if params.drift_memory_s > 0.0 else 0.0
    rc[RC_DRIFT_K] = params.drift_threshold
    rc[RC_DRIFT_ALARM] = params.drift_alarm if params.drift_memory_s > 0.0 else 0.0
    rc[RC_DRIFT_ALARM_BLOCKS] = max(1, round(params.drift_alarm_s / block_s))
    rc[RC_DRIFT_ACCEPT] = params.drift_accept
    rc[RC_DRIFT_ACCEPT_BLOCKS] = max(1, round(params.drift_accept_s / block_s))
    rc[RC_DRIFT_COMMIT_BLOCKS] = max(0, round(params.drift_commit_s / block_s))
    rc[RC_DRIFT_STD_R] = params.drift_max_std_kg * r
    rc[RC_RELOCATE_SLOTS] = min(N_RING, round(params.change_relocate_s / (RING_BLOCKS * block_s)))
    rc[RC_RELOCATE_MARGIN] = RELOCATE_MARGIN
    rc[RC_CAND_MIN_BLOCKS] = round(CANDIDATE_MIN_S / block_s)
    rc[RC_NOISE_START_BLOCKS] = round(params.noise_start_s / block_s)
    rc[RC_ACCEPT_BLOCKS] = max(1, round(params.change_accept_s / block_s))
    rc[RC_CAND_MAX] = max(1, round(params.change_candidate_s / block_s))
    rc[RC_FLOOR_V] = 0.002**2  # (m/s^2)^2, ~1/10 of the default disturbance's block residual
    rc[RC_FLOOR_W] = 0.01**2  # (rad/s^2)^2
    rc[RC_BLOCK_S] = block_s
    rc[RC_EFFORT_LEAD] = params.effort_lead_s
    rc[RC_VOLTAGE_LAG] = model.voltage_lag_s
    rc[RC_CURVATURE] = 1.0 if params.curvature_correction else 0.0
    rc[RC_CARRY] = 1.0 if params.change_carry else 0.0
    rc[RC_CARRY_CD] = params.change_carry_cd_std_m
    m_eff, j_eff = model.nominal_mass_eff_kg, model.nominal_inertia_eff_kg_m2
    md = model.robot_mass_kg * -model.robot_com_x_m
    b_w = model.wheel_viscous_nm_s_per_rad
    c_m, c_t = 1.0 / (r * m_eff), sep / (2.0 * r * j_eff)
    c_v, c_w = -2.0 * b_w / (r * r * m_eff), -b_w * sep * sep / (2.0 * r * r * j_eff)
    # Prior: nominal robot; weight in 'blocks of typical signal'; spread wide enough for 50 kg at 0.3 m.
    typical_v, typical_w = (1.0, 0.05, 0.05), (0.1, 0.1, 0.02)
    spread_v = (abs(c_v) + 0.5, 0.3, 0.7 * c_m)
    spread_w = (abs(c_w) + 0.5, 5.0, 0.7 * c_t)
    for base, theta0, typical, spread in (
        (RC_EQ_V, (c_v, md / m_eff, c_m), typical_v, spread_v),
        (RC_EQ_W, (c_w, md / j_eff, c_t), typical_w, spread_w),
    ):
        rc[base + EQ_THETA0 : base + EQ_THETA0 + 3] = theta0
        rc[base + EQ_LAMBDA : base + EQ_LAMBDA + 3] = np.asarray(typical) * params.prior_blocks
        rc[base + EQ_PRIOR_VAR : base + EQ_PRIOR_VAR + 3] = np.asarray(spread) ** 2
    # Early in a run the yaw equation barely separates J_eff from c_j (both scale together: J_eff fell to
    # 0.006-0.07 kg m^2 at 2-4 s against 0.3-0.4), and m d and the noise statistics inherited that. A payload
    # moves J_eff by tens of per cent, not tenfold: the nominal J_eff and yaw friction get extra weight
    # that fades over early_prior_s, so it leaves no bias once the data carry J_eff (README, issue 9).
    rc[RC_EARLY_W : RC_EARLY_W + 3] = np.asarray(typical_w) * (params.early_prior_blocks, 0.0,
                                                                     params.early_prior_blocks)
    rc[RC_EARLY_GAMMA] = np.exp(-block_s / params.early_prior_s)
    return rc
