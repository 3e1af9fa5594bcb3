"""The armature check's rows from a simulated run or a bag's estimator inputs, and the check over time.

Row j (a joint_states sample after the first): the measured currents i_j and i_j-1 (effort / the
model's eta K_t), the mean wheel speed (w_j + w_j-1) / 2 and the mean voltage applied over
[t_j-1, t_j). An offline run's log holds the voltage applied over [t_k, t_k+1) at row k; a bag's
/wheel_voltage of joint state j are those with bag times in [t_j-1, t_j) (replay/inputs.py), which is
that interval for a simulated bag; a live recording may time each one period later, so for a bag with
one voltage per sample both timings are fitted and the one with the smaller residual is kept.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.model_check.check import ModelArmature, ModelCheck, check_armature, no_verdict
from evarobot_lowlevel.model_check.electrical import RunningArmature

if TYPE_CHECKING:
    from evarobot_lowlevel.sim.log import SimLog
    from evarobot_lowlevel.sim.params import Scenario

Array = NDArray[np.float64]
WHEELS = ('left', 'right')  # columns, as joint_states
NO_CURRENT = 'armature equation not tested: joint_states carry no effort (no measured current)'
NO_VOLTAGE = 'armature equation not tested: no /wheel_voltage'


@dataclasses.dataclass(frozen=True)
class ArmatureRows:
    """Rows of both wheels: time (s) of each, and per wheel column [left, right] the row's signals."""

    time_s: Array
    current_a: Array  # (n, 2) i_j
    current_prev_a: Array  # (n, 2) i_j-1
    speed_rad_s: Array  # (n, 2) mean wheel speed over the interval
    voltage_v: Array  # (n, 2) mean voltage applied over the interval

    def later(self) -> ArmatureRows:
        """The rows with each voltage taken from the next row (a bag timing voltages one period late)."""
        shift = lambda a: a[:-1]  # noqa: E731
        return ArmatureRows(shift(self.time_s), shift(self.current_a), shift(self.current_prev_a),
                            shift(self.speed_rad_s), self.voltage_v[1:])


def model_armature(scenario: Scenario) -> ModelArmature:
    """The model's R_a and eta K_b."""
    motor = scenario.motor
    return ModelArmature(motor.resistance_ohm, motor.gear_ratio * motor.back_emf_constant_v_s_per_rad)


def torque_per_a(scenario: Scenario) -> float:
    """The model's eta K_t: effort / it is the measured current."""
    return scenario.motor.gear_ratio * scenario.motor.torque_constant_nm_per_a


def rows_from_samples(time_s: Array, velocity_rad_s: Array, effort_nm: Array, voltage_v: Array,
                      per_a: float) -> ArmatureRows:
    """Rows from per-sample arrays: voltage_v[j] is the mean voltage over [t_j-1, t_j) (row 0 unused)."""
    current = np.asarray(effort_nm, np.float64) / per_a
    vel = np.asarray(velocity_rad_s, np.float64)
    return ArmatureRows(np.asarray(time_s, np.float64)[1:], current[1:], current[:-1], 0.5 * (vel[1:] + vel[:-1]),
                        np.asarray(voltage_v, np.float64)[1:])


def rows_of_log(log: SimLog, scenario: Scenario) -> ArmatureRows | None:
    """Rows of an offline run (None: the run's joint_states carry no effort)."""
    from evarobot_lowlevel.sim import kernel as sk

    if not scenario.joint_states.effort:
        return None
    per_a = torque_per_a(scenario)
    if log.joint_states is not None:
        js = log.joint_states
        return rows_from_samples(js[:, sk.J_STAMP], js[:, sk.J_VEL:sk.J_VEL + 2], js[:, sk.J_EFF:sk.J_EFF + 2],
                                 js[:, sk.J_VOLT:sk.J_VOLT + 2], per_a)
    volt = np.vstack([np.full((1, 2), np.nan), log.voltage_v[:-1]])  # row k: applied over [t_k-1, t_k)
    return rows_from_samples(log.time_s, log.joint_vel_rad_s, log.joint_effort_nm, volt, per_a)


def rows_of_inputs(inp: dict[str, np.ndarray], scenario: Scenario) -> tuple[ArmatureRows | None, str]:
    """Rows of a bag's estimator inputs (replay/inputs.py), or None and why not."""
    effort = np.column_stack([inp['effort_left'], inp['effort_right']])
    if not np.isfinite(effort).any():
        return None, NO_CURRENT
    count = np.asarray(inp['volt_count'], np.float64)
    if not (count[1:] > 0).any():
        return None, NO_VOLTAGE
    volt = np.column_stack([inp['volt_left'], inp['volt_right']]) / np.where(count > 0, count, np.nan)[:, None]
    t_s = (np.asarray(inp['stamp_ns'], np.int64) - int(inp['stamp_ns'][0])) / 1e9
    return rows_from_samples(t_s, np.column_stack([inp['vel_left'], inp['vel_right']]), effort, volt,
                             torque_per_a(scenario)), ''


def fit_rows(rows: ArmatureRows) -> dict[str, RunningArmature]:
    """Both wheels' running fits over every row."""
    fits = {}
    for col, wheel in enumerate(WHEELS):
        fit = RunningArmature()
        fit.add(rows.current_a[:, col], rows.current_prev_a[:, col], rows.speed_rad_s[:, col], rows.voltage_v[:, col])
        fits[wheel] = fit
    return fits


def best_timing(rows: ArmatureRows, model: ModelArmature) -> ArmatureRows:
    """`rows` or `rows.later()`, whichever fits with the smaller residual noise (a bag's voltage timing)."""
    later = rows.later()
    noise = [check_armature({w: f.estimate() for w, f in fit_rows(r).items()}, model).noise_v for r in (rows, later)]
    return later if noise[1] and (not noise[0] or sum(noise[1]) < sum(noise[0])) else rows


def check_rows(rows: ArmatureRows | None, model: ModelArmature, note: str = NO_CURRENT) -> ModelCheck:
    """The check over every row (`note` when there are none)."""
    if rows is None:
        return no_verdict(note)
    return check_armature({w: f.estimate() for w, f in fit_rows(rows).items()}, model)


def checks_over_time(rows: ArmatureRows | None, model: ModelArmature, times_s: Array) -> list[ModelCheck]:
    """The running check at each of `times_s` (increasing), from the rows up to that time."""
    if rows is None:
        return [no_verdict(NO_CURRENT)] * len(times_s)
    fits = {w: RunningArmature() for w in WHEELS}
    out: list[ModelCheck] = []
    start = 0
    ends = np.searchsorted(rows.time_s, np.asarray(times_s, np.float64) + 1e-9, side='right')
    for end in ends:
        if end > start:
            for col, wheel in enumerate(WHEELS):
                sl = slice(start, end)
                fits[wheel].add(rows.current_a[sl, col], rows.current_prev_a[sl, col], rows.speed_rad_s[sl, col],
                                rows.voltage_v[sl, col])
            start = end
        out.append(check_armature({w: f.estimate() for w, f in fits.items()}, model))
    return out
