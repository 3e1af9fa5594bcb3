"""Calibrate a model from bags of the robot with a known payload: every fit that the bags' signals allow."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from evarobot_lowlevel.calibration.data import WheelRecord, read_wheel_record, voltage_one_later
from evarobot_lowlevel.calibration.electrical import ArmatureFit, ArmatureValues, fit_armature
from evarobot_lowlevel.calibration.geometry import Geometry, GeometryFit, fit_geometry
from evarobot_lowlevel.calibration.mechanical import Body, TorqueFit, WheelTorque, fit_torque
from evarobot_lowlevel.model.params import mass_properties

if TYPE_CHECKING:
    from evarobot_lowlevel.sim.params import Scenario

MIN_WHEEL_SPEED_RAD_S = 1.0  # a bag whose wheels never turn faster than this identifies nothing
NO_CURRENT = ('without effort (no measured current) R_a, K_b, the torque scale and the viscous friction are '
              'not identifiable one by one: only s / R_a (wheel torque per volt) and s eta K_b / R_a + b (the '
              'total damping) are; and a torque scale error is the same as a heavier robot unless the current is '
              'measured (calibrate with effort)')
NO_REFERENCE = ('without a pose reference (--reference-topic) the wheel radii and the separation are not '
                'identified: the model\'s are kept, and a radius error biases the torque scale (by twice its share)')


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Every fit of one calibration and the model it started from."""

    bags: tuple[str, ...]
    model: Scenario  # its motor, robot and payload are the model
    armature: list[ArmatureFit] | None
    torque: list[TorqueFit] | None
    geometry: GeometryFit | None
    notes: tuple[str, ...]
    seconds: float
    duration_s: float  # bag time calibrated from

    @property
    def gear_ratio(self) -> float:
        """eta of the model (motor turns per wheel turn)."""
        return float(self.model.motor.gear_ratio)


def model_geometry(scenario: Scenario) -> Geometry:
    """The model's geometry: each wheel's radius (wheel_radius_m x its multiplier) and the separation of `robot.*`."""
    robot = scenario.robot
    return Geometry(robot.wheel_radius_m * robot.left_wheel_radius_multiplier,
                    robot.wheel_radius_m * robot.right_wheel_radius_multiplier, robot.wheel_separation_m)


def model_armature(scenario: Scenario) -> ArmatureValues:
    """The model's armature (R_a, eta K_b, L_a)."""
    motor = scenario.motor
    return ArmatureValues(motor.resistance_ohm, motor.gear_ratio * motor.back_emf_constant_v_s_per_rad,
                          motor.inductance_h)


def model_torque(scenario: Scenario, per_volt: bool) -> WheelTorque:
    """The model's wheel torque parameters (per volt: s / R_a and s eta K_b / R_a + b)."""
    motor = scenario.motor
    eta = motor.gear_ratio
    s, b = eta * motor.torque_constant_nm_per_a, eta**2 * motor.viscous_friction_nm_s_per_rad
    if per_volt:
        return WheelTorque(s / motor.resistance_ohm, s * eta * motor.back_emf_constant_v_s_per_rad / motor.resistance_ohm
                           + b, 0.0)
    return WheelTorque(s, b, 0.0)


def body_of(scenario: Scenario) -> Body:
    """The known robot (robot.* and payload.* of the model) as the body equations need it."""
    props = mass_properties(scenario.robot, scenario.payload)
    motor = scenario.motor
    return Body(props.mass_kg, props.d_m, props.inertia_p_kg_m2, motor.gear_ratio**2 * motor.rotor_inertia_kg_m2)


def _align_voltages(recs: list[WheelRecord], model: ArmatureValues) -> tuple[list[WheelRecord], int]:
    """Each record with current and voltage at the control rate, its voltages as they fit the armature
    equation best: as timed (applied from their bag time on) or one sample later; and how many moved."""
    out, moved = [], 0
    for rec in recs:
        if rec.current_a is None or rec.voltage_v is None or rec.voltages_per_sample != 1.0:
            out.append(rec)
            continue
        later = voltage_one_later(rec)
        rms = [float(np.mean([np.sqrt(np.mean(f.residual_after_v**2)) for f in fit_armature([r], model)]))
               for r in (rec, later)]
        before, after = (r if np.isfinite(r) else np.inf for r in rms)  # a fit that failed (a <= 0) is worst
        moved += after < before
        out.append(later if after < before else rec)
    return out, moved


def calibrate_records(records: Sequence[WheelRecord], scenario: Scenario, bags: Sequence[str] = ()) -> Calibration:
    """Fit what the records allow: geometry (with a reference), armature (current and voltage), torque."""
    start = time.perf_counter()
    recs = list(records)
    fastest = max(float(np.max(np.abs(r.velocity_rad_s))) for r in recs)
    if fastest < MIN_WHEEL_SPEED_RAD_S:
        raise ValueError(f'the wheels hardly turn (at most {fastest:.3g} rad/s): calibration needs a moving robot '
                         '(e.g. evarobot sim/run --trajectory calibrate)')
    notes: list[str] = []
    geometry = armature = torque = None
    base = model_geometry(scenario)
    if any(r.reference is not None for r in recs):
        geometry = fit_geometry(recs, base)
    else:
        notes.append(NO_REFERENCE)
    if not any(r.current_a is not None for r in recs):
        notes.append(NO_CURRENT)
    elif not any(r.voltage_v is not None for r in recs):
        notes.append('without /wheel_voltage R_a, K_b and L_a are not identified (the torque fit needs only current)')
    else:
        both = [r for r in recs if r.current_a is not None and r.voltage_v is not None]
        rates = [r for r in both if r.voltages_per_sample == 1.0]
        if len(rates) < len(both):
            notes.append('joint_states slower than /wheel_voltage in some bags: the armature recursion needs one '
                         'voltage per sample (joint_states at the control rate); those bags are left out of it')
        if rates:
            recs, shifted = _align_voltages(recs, model_armature(scenario))
            if shifted:
                notes.append(f'/wheel_voltage timed at the end of its period in {shifted} bag(s) (a live '
                             'recording): taken one sample later')
            rates = [r for r in recs if r.current_a is not None and r.voltage_v is not None
                     and r.voltages_per_sample == 1.0]
            armature = fit_armature(rates, model_armature(scenario))
        else:
            notes.append('R_a, K_b and L_a are not identified (no bag with joint_states at the control rate)')
    if any(r.current_a is not None or r.voltage_v is not None for r in recs):
        per_volt = not any(r.current_a is not None for r in recs)
        torque = fit_torque(recs, body_of(scenario), geometry.value if geometry else base,
                            model_torque(scenario, per_volt), base)
    seconds = time.perf_counter() - start
    return Calibration(tuple(bags) or tuple(r.path for r in recs), scenario, armature, torque, geometry,
                       tuple(notes), seconds, sum(r.duration_s for r in recs))


def calibrate_bags(paths: Sequence[str], scenario: Scenario, reference_topic: str | None) -> Calibration:
    """Read every bag (BagError on a bad one) and calibrate; `seconds` counts reading and fitting."""
    start = time.perf_counter()
    motor = scenario.motor
    records = [read_wheel_record(p, motor.gear_ratio * motor.torque_constant_nm_per_a, reference_topic) for p in paths]
    result = calibrate_records(records, scenario, paths)
    notes = tuple(dict.fromkeys(n for r in records for n in r.notes)) + result.notes
    return dataclasses.replace(result, seconds=time.perf_counter() - start, notes=notes)
