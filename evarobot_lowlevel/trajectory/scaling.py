"""Can the robot follow the reference? Checks against the limits and the motors, and time scaling.

Slowing a reference down k times along the same path divides v and w by k and their rates by k^2.
The voltage a wheel needs (eq. 24 and eq. 1-3, steady current, the payload as configured or
estimated) is then E(k) = A / k^2 + B / k: A from the inertial and Coriolis torques, B from the
back-emf and the viscous friction. The smallest k >= 1 that keeps every sample within
`limit_margin` of each velocity and acceleration limit and within `voltage_margin` of the supply
is the stretch.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from evarobot_lowlevel.control.params import LimitParams
from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.model.dynamics import BodyConstants
from evarobot_lowlevel.model.params import MotorParams, PayloadParams, RobotParams
from evarobot_lowlevel.trajectory import Trajectory, TrajectoryParams, trajectory_constants, velocities

SAMPLES = 4000
MAX_STRETCH = 100.0


@dataclasses.dataclass(frozen=True)
class Feasibility:
    """What the unscaled reference asks for, what is allowed, and the stretch chosen."""

    peak_v_mps: float
    peak_w_radps: float
    peak_a_mps2: float
    peak_alpha_radps2: float
    peak_voltage_v: float
    allowed_voltage_v: float
    needed_stretch: float  # smallest k that makes the reference feasible
    stretch: float  # the one used: needed_stretch with time_scaling auto, 1 with off
    problems: tuple[str, ...]  # limits the unscaled reference breaks, with the numbers

    @property
    def feasible(self) -> bool:
        """The reference as used stays within every limit and the voltage margin."""
        return self.stretch >= self.needed_stretch * (1.0 - 1e-9)

    def message(self) -> str:
        """One line for the log: what was done, with the numbers."""
        if not self.problems:
            return ''
        what = '; '.join(self.problems)
        if self.stretch > 1.0:
            return f'reference slowed down {self.stretch:.3f}x in time along the same path ({what})'
        return (f'reference cannot be followed ({what}); trajectory.time_scaling: auto would slow it down '
                f'{self.needed_stretch:.3f}x')


def _horizon_s(params: TrajectoryParams, duration_s: float) -> float:
    """Time over which the reference is checked: one lap of the eight, else the run."""
    if params.kind == 'eight':
        return params.period_s
    return max(duration_s, 1e-3)


def _sample(params: TrajectoryParams, duration_s: float) -> tuple[np.ndarray, ...]:
    """v, w, dv/dt, dw/dt of the unscaled reference over its horizon (central differences)."""
    horizon = _horizon_s(params, duration_s)
    times = np.linspace(0.0, horizon, SAMPLES)
    delta = 1e-4 * horizon
    before, now, after = velocities(np.concatenate([times - delta, times, times + delta]),
                                    trajectory_constants(params)).reshape(3, SAMPLES, 2)
    a = (after[:, 0] - before[:, 0]) / (2.0 * delta)
    alpha = (after[:, 1] - before[:, 1]) / (2.0 * delta)
    return now[:, 0], now[:, 1], a, alpha


def _voltage_terms(v, w, a, alpha, body: BodyConstants) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) per sample and wheel (columns right, left): E = A/k^2 + B/k."""
    r, sep = body.r, body.sep
    md = body.mass_kg * body.d_m
    tau_sum = r * (body.mass_eff_kg * a + md * w * w)  # eq. (24a)
    tau_diff = 2.0 * r / sep * (body.inertia_eff_kg_m2 * alpha - md * v * w)  # eq. (24b)
    w_wheel = np.stack([(v + 0.5 * sep * w) / r, (v - 0.5 * sep * w) / r], axis=1)
    inv_kt = 1.0 / body.torque_per_a
    quad = np.stack([0.5 * (tau_sum + tau_diff), 0.5 * (tau_sum - tau_diff)], axis=1) * body.resistance_ohm * inv_kt
    lin = (body.resistance_ohm * inv_kt * body.wheel_viscous + body.emf_per_rad_s) * w_wheel
    return quad, lin


def check_reference(params: TrajectoryParams, limits: LimitParams, motor: MotorParams, robot: RobotParams,
                    payload: PayloadParams, duration_s: float) -> Feasibility:
    """Check the reference against limits and motors for this payload; choose the stretch."""
    v, w, a, alpha = _sample(params, duration_s)
    body = BodyConstants.build(motor, robot, payload)
    quad, lin = _voltage_terms(v, w, a, alpha, body)
    margin, allowed_v = params.limit_margin, params.voltage_margin * motor.supply_voltage_v
    needs: list[tuple[float, str]] = []

    def bound(values: np.ndarray, enabled: bool, low: float, high: float, power: int, name: str, unit: str) -> None:
        if not enabled:
            return
        peak_hi, peak_lo = float(np.max(values)), float(np.min(values))
        k = 1.0
        if peak_hi > 0.0:
            k = max(k, (peak_hi / (margin * high)) ** (1.0 / power) if high > 0 else math.inf)
        if peak_lo < 0.0:
            k = max(k, (peak_lo / (margin * low)) ** (1.0 / power) if low < 0 else math.inf)
        if k > 1.0:
            worst = peak_hi if abs(peak_hi) >= abs(peak_lo) else peak_lo
            needs.append((k, f'{name} {worst:.3g} {unit} against the limit {high if worst > 0 else low:.3g} {unit}'))

    bound(v, limits.linear_has_velocity_limits, limits.linear_min_velocity_mps, limits.linear_max_velocity_mps,
          1, 'v', 'm/s')
    bound(w, limits.angular_has_velocity_limits, limits.angular_min_velocity_radps,
          limits.angular_max_velocity_radps, 1, 'w', 'rad/s')
    bound(a, limits.linear_has_acceleration_limits, limits.linear_min_acceleration_mps2,
          limits.linear_max_acceleration_mps2, 2, 'dv/dt', 'm/s^2')
    bound(alpha, limits.angular_has_acceleration_limits, limits.angular_min_acceleration_radps2,
          limits.angular_max_acceleration_radps2, 2, 'dw/dt', 'rad/s^2')
    peak_voltage = float(np.max(np.abs(quad + lin)))
    k_volt = _voltage_stretch(quad, lin, allowed_v)
    if k_volt > 1.0:
        needs.append((k_volt, f'wheel voltage {peak_voltage:.3g} V against {allowed_v:.3g} V '
                              f'({100 * params.voltage_margin:.0f} % of {motor.supply_voltage_v:.3g} V) '
                              f'with {payload.mass_kg:.3g} kg payload'))
    needed = max([1.0] + [k for k, _ in needs])
    # A few per cent more than the bare minimum, so that rounding never leaves a sample on a limit.
    needed = needed * 1.001 if needed > 1.0 else 1.0
    if params.time_scaling == 'auto' and needed > MAX_STRETCH:
        raise ParameterError(f'trajectory.time_scaling = auto cannot make the reference feasible even '
                             f'{MAX_STRETCH:.0f}x slower: {"; ".join(t for _, t in needs)}')
    stretch = needed if params.time_scaling == 'auto' else 1.0
    return Feasibility(
        peak_v_mps=float(np.max(np.abs(v))), peak_w_radps=float(np.max(np.abs(w))),
        peak_a_mps2=float(np.max(np.abs(a))), peak_alpha_radps2=float(np.max(np.abs(alpha))),
        peak_voltage_v=peak_voltage, allowed_voltage_v=allowed_v, needed_stretch=needed, stretch=stretch,
        problems=tuple(text for _, text in needs),
    )


def _voltage_stretch(quad: np.ndarray, lin: np.ndarray, allowed_v: float) -> float:
    """Smallest k >= 1 with |quad/k^2 + lin/k| <= allowed everywhere (bisection; inf if none <= MAX_STRETCH)."""
    def ok(k: float) -> bool:
        return bool(np.all(np.abs(quad / (k * k) + lin / k) <= allowed_v))

    if ok(1.0):
        return 1.0
    if not ok(MAX_STRETCH):
        return math.inf
    low, high = 1.0, MAX_STRETCH
    for _ in range(60):
        mid = 0.5 * (low + high)
        if ok(mid):
            high = mid
        else:
            low = mid
    return high


def scaled_trajectory(scenario) -> tuple[Trajectory, Feasibility]:
    """The reference as it will be run for a Scenario (trajectory, limits, motor, robot, payload, sim)."""
    check = check_reference(scenario.trajectory, scenario.limits, scenario.motor, scenario.robot,
                            scenario.payload, scenario.sim.duration_s)
    stretch = check.stretch if math.isfinite(check.stretch) else 1.0
    return Trajectory(scenario.trajectory, stretch), check
