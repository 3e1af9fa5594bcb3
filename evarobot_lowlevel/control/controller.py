"""Streaming wheel-speed controller: one PI step per wheel measurement."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.control import feedforward as ff
from evarobot_lowlevel.control import kernels as k
from evarobot_lowlevel.control.params import LimitParams, PIParams
from evarobot_lowlevel.model.params import MotorParams, RobotParams, reflected_rotor


@dataclasses.dataclass(frozen=True)
class ControllerParams:
    """Gains, limits and the robot constants the controller needs."""

    pi: PIParams = PIParams()
    limits: LimitParams = LimitParams()
    robot: RobotParams = RobotParams()
    motor: MotorParams = MotorParams()
    period_s: float = 0.001


def controller_constants(params: ControllerParams) -> NDArray[np.float64]:
    """Constant vector of the PI kernel."""
    pi = params.pi
    cc = np.zeros(k.CC_SIZE)
    cc[k.CC_KP_R], cc[k.CC_KI_R] = pi.kp_right_v_s_per_rad, pi.ki_right_v_per_rad
    cc[k.CC_KP_L], cc[k.CC_KI_L] = pi.kp_left_v_s_per_rad, pi.ki_left_v_per_rad
    cc[k.CC_VSUP] = params.motor.supply_voltage_v
    conditional = pi.anti_windup == 'conditional'
    cc[k.CC_MODE] = k.MODE_CONDITIONAL if conditional else k.MODE_BACK_CALCULATION
    for kp, ki, idx in ((cc[k.CC_KP_R], cc[k.CC_KI_R], k.CC_AW_R), (cc[k.CC_KP_L], cc[k.CC_KI_L], k.CC_AW_L)):
        tracking_s = pi.tracking_time_s if pi.tracking_time_s > 0 else (kp / ki if ki > 0 else 0.0)
        cc[idx] = 1.0 / (ki * tracking_s) if ki > 0 and tracking_s > 0 else 0.0
    cc[k.CC_H] = params.period_s
    cc[k.CC_R], cc[k.CC_SEP] = params.robot.wheel_radius_m, params.robot.wheel_separation_m
    cc[k.CC_K_R], cc[k.CC_K_L] = params.robot.right_wheel_radius_multiplier, params.robot.left_wheel_radius_multiplier
    motor = params.motor
    cc[k.CC_FF] = 0.0 if pi.feedforward == 'none' else 1.0
    cc[k.CC_RES] = motor.resistance_ohm
    cc[k.CC_EMF] = motor.gear_ratio * motor.back_emf_constant_v_s_per_rad
    cc[k.CC_INV_KT] = 1.0 / (motor.gear_ratio * motor.torque_constant_nm_per_a)
    cc[k.CC_VISC] = motor.gear_ratio**2 * motor.viscous_friction_nm_s_per_rad
    return cc


def nominal_model(params: ControllerParams) -> tuple[float, float, float]:
    """Payload (0 kg), J_t about P and d of the robot without payload."""
    robot = params.robot
    return 0.0, robot.inertia_kg_m2 + robot.mass_kg * robot.com_x_m**2, -robot.com_x_m


def adaptive_constants(params: ControllerParams) -> NDArray[np.float64]:
    """Constant vector of the adaptive model choice (control.feedforward, FAC_* layout)."""
    pi = params.pi
    nominal = nominal_model(params)
    fac = np.zeros(ff.FAC_SIZE)
    fac[ff.FAC_NOM : ff.FAC_NOM + 3] = nominal
    fac[ff.FAC_S0 : ff.FAC_S0 + 3] = (pi.feedforward_payload_std_kg, pi.feedforward_inertia_std_kg_m2,
                                       pi.feedforward_d_std_m)
    fac[ff.FAC_LOW : ff.FAC_LOW + 3] = 0.0, nominal[1], -pi.feedforward_max_d_m
    fac[ff.FAC_HIGH : ff.FAC_HIGH + 3] = (pi.feedforward_max_payload_kg,
                                           max(pi.feedforward_max_inertia_kg_m2, nominal[1]), pi.feedforward_max_d_m)
    fac[ff.FAC_RATE : ff.FAC_RATE + 3] = (pi.feedforward_payload_rate_kg_per_s,
                                           pi.feedforward_inertia_rate_kg_m2_per_s, pi.feedforward_d_rate_m_per_s)
    fac[ff.FAC_SPREAD_S] = pi.feedforward_spread_time_s
    fac[ff.FAC_HOLD_S] = pi.feedforward_change_hold_s
    fac[ff.FAC_MIN_EXC] = pi.feedforward_min_excitation
    fac[ff.FAC_MIN_EXC_PAPER] = pi.feedforward_min_excitation_paper
    fac[ff.FAC_DOUBT_GAIN] = pi.feedforward_doubt_gain
    fac[ff.FAC_GAIN_RATE] = pi.feedforward_gain_rate_per_s
    fac[ff.FAC_ROBOT_M] = params.robot.mass_kg
    fac[ff.FAC_EXTRA_M], fac[ff.FAC_EXTRA_J] = reflected_rotor(params.motor, params.robot)
    return fac


def limiter_constants(limits: LimitParams) -> NDArray[np.float64]:
    """Constant vector of the limiter kernel (+-inf where a limit is disabled)."""
    inf = math.inf
    lc = np.array([-inf, inf, -inf, inf, -inf, inf, -inf, inf])
    if limits.linear_has_velocity_limits:
        lc[k.LC_V_MIN], lc[k.LC_V_MAX] = limits.linear_min_velocity_mps, limits.linear_max_velocity_mps
    if limits.linear_has_acceleration_limits:
        lc[k.LC_A_MIN], lc[k.LC_A_MAX] = limits.linear_min_acceleration_mps2, limits.linear_max_acceleration_mps2
    if limits.angular_has_velocity_limits:
        lc[k.LC_W_MIN], lc[k.LC_W_MAX] = limits.angular_min_velocity_radps, limits.angular_max_velocity_radps
    if limits.angular_has_acceleration_limits:
        lc[k.LC_AW_MIN] = limits.angular_min_acceleration_radps2
        lc[k.LC_AW_MAX] = limits.angular_max_acceleration_radps2
    return lc


def initial_controller_state(params: ControllerParams, v_mps: float, w_radps: float,
                             voltages_rl: tuple[float, float]) -> NDArray[np.float64]:
    """Bumpless start: integrators hold the voltages (right, left) that keep the robot at (v, w).

    With feedforward the integrators hold only what the (nominal) model's steady voltage leaves over, at
    the gain it starts with (1).
    """
    cs = empty_controller_state(params)
    pi = params.pi
    held = list(voltages_rl)
    if pi.feedforward != 'none':
        cc = controller_constants(params)
        steady = ff.feedforward_voltages(v_mps, w_radps, 0.0, 0.0, cs[k.CS_MEFF], cs[k.CS_JEFF], cs[k.CS_MD],
                                         cc[k.CC_R], cc[k.CC_SEP], cc[k.CC_RES], cc[k.CC_EMF],
                                         cc[k.CC_INV_KT], cc[k.CC_VISC], cc[k.CC_K_R], cc[k.CC_K_L])
        held[0] -= cs[k.CS_FF_GAIN] * steady[0]
        held[1] -= cs[k.CS_FF_GAIN] * steady[1]
    cs[k.CS_I_R] = held[0] / pi.ki_right_v_per_rad if pi.ki_right_v_per_rad > 0 else 0.0
    cs[k.CS_I_L] = held[1] / pi.ki_left_v_per_rad if pi.ki_left_v_per_rad > 0 else 0.0
    cs[k.CS_V], cs[k.CS_W] = v_mps, w_radps
    return cs


def empty_controller_state(params: ControllerParams) -> NDArray[np.float64]:
    """Controller state at rest, the feedforward model at the nominal robot."""
    cs = np.zeros(k.CS_SIZE)
    ff.model_into_state(cs, k.CS_MEFF, *nominal_model(params), adaptive_constants(params))
    cs[k.CS_FF_GAIN] = 1.0
    return cs


class WheelController:
    """cmd_vel (v, w) and measured wheel speeds in, armature voltages out; 0 V on bad input."""

    def __init__(self, params: ControllerParams, state: NDArray[np.float64] | None = None) -> None:
        """Start from `state` (integrators, last command) or from rest."""
        self.params = params
        self.cc = controller_constants(params)
        self.lc = limiter_constants(params.limits)
        self.state = empty_controller_state(params) if state is None else np.array(state, dtype=float)
        self.fac = adaptive_constants(params)
        self.adaptive = ff.initial_adaptive_state(self.fac)

    def set_params(self, params: ControllerParams) -> None:
        """Change gains, limits or feedforward settings at run time; integrators and model are kept."""
        self.params = params
        self.cc = controller_constants(params)
        self.lc = limiter_constants(params.limits)
        self.fac = adaptive_constants(params)

    def estimate(self, payload_kg: float, inertia_kg_m2: float, d_m: float, dt_s: float) -> None:
        """Adaptive mode: an estimate (estimator/inertia) came; dt_s since the previous one."""
        if self.params.pi.feedforward == 'adaptive':
            ff.adapt_values(self.adaptive, self.fac, self.state, k.CS_MEFF, payload_kg, inertia_kg_m2, d_m, dt_s)

    def estimate_health(self, std_payload_kg: float, std_inertia_kg_m2: float, std_d_m: float,
                        excitation: float, changes: int, paper: bool = False) -> None:
        """Adaptive mode: the estimator's standard deviations, excitation and change count (diagnostics)."""
        ff.adapt_health(self.adaptive, self.fac, std_payload_kg, std_inertia_kg_m2, std_d_m, excitation,
                        float(changes), paper)

    def model_in_use(self) -> dict[str, object]:
        """Which parameters the feedforward uses now, and why (for diagnostics)."""
        mode = self.params.pi.feedforward
        nominal = nominal_model(self.params)
        used = self.adaptive[ff.FA_USED : ff.FA_USED + 3] if mode == 'adaptive' else nominal
        source = ff.REASONS[int(self.adaptive[ff.FA_REASON])] if mode == 'adaptive' else mode
        gain = 0.0 if mode == 'none' else float(self.state[k.CS_FF_GAIN])
        return {'feedforward': mode, 'source': 'PI alone' if mode == 'none' else source,
                'payload_kg': float(used[0]), 'inertia_kg_m2': float(used[1]), 'd_m': float(used[2]),
                'gain': gain}

    def step(self, v_cmd: float, w_cmd: float, w_meas_right: float, w_meas_left: float) -> tuple[float, ...]:
        """One period: (E_right, E_left, w_ref_right, w_ref_left)."""
        return k.control_step(v_cmd, w_cmd, w_meas_right, w_meas_left, self.state, self.cc, self.lc)
