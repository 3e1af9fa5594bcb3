"""Streaming wheel-speed controller: one PI step per wheel measurement."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.control import kernels as k
from evarobot_lowlevel.control.params import LimitParams, PIParams
from evarobot_lowlevel.model.params import MotorParams, RobotParams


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
    return cc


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
    """Bumpless start: integrators hold the voltages (right, left) that keep the robot at (v, w)."""
    cs = np.zeros(k.CS_SIZE)
    pi = params.pi
    cs[k.CS_I_R] = voltages_rl[0] / pi.ki_right_v_per_rad if pi.ki_right_v_per_rad > 0 else 0.0
    cs[k.CS_I_L] = voltages_rl[1] / pi.ki_left_v_per_rad if pi.ki_left_v_per_rad > 0 else 0.0
    cs[k.CS_V], cs[k.CS_W] = v_mps, w_radps
    return cs


class WheelController:
    """cmd_vel (v, w) and measured wheel speeds in, armature voltages out; 0 V on bad input."""

    def __init__(self, params: ControllerParams, state: NDArray[np.float64] | None = None) -> None:
        """Start from `state` (integrators, last command) or from rest."""
        self.params = params
        self.cc = controller_constants(params)
        self.lc = limiter_constants(params.limits)
        self.state = np.zeros(k.CS_SIZE) if state is None else np.array(state, dtype=float)

    def set_params(self, params: ControllerParams) -> None:
        """Change gains or limits at run time; the integrators are kept."""
        self.params = params
        self.cc = controller_constants(params)
        self.lc = limiter_constants(params.limits)

    def step(self, v_cmd: float, w_cmd: float, w_meas_right: float, w_meas_left: float) -> tuple[float, ...]:
        """One period: (E_right, E_left, w_ref_right, w_ref_left)."""
        return k.control_step(v_cmd, w_cmd, w_meas_right, w_meas_left, self.state, self.cc, self.lc)
