"""PI gains for a calibrated motor that keep the wheel-speed loop's closed-loop poles (eqs. (27), (28)).

A wheel driven by the voltage e, the armature's inductance neglected (L_a / R_a is about 1 ms, the loop's
fast pole about 8 ms), obeys J dω/dt = k e − D ω with the torque per volt k = s / R_a and the total
damping D = s η K_b / R_a + b (s the torque scale, b the wheel's viscous friction). The PI of eq. (27),
e = K_P (ω* − ω) + K_I ∫(ω* − ω) dt, closes it to the characteristic polynomial
J λ² + (D + K_P k) λ + K_I k. Keeping K_I k and D + K_P k of the model's loop keeps both poles (bandwidth
and damping) for every inertia J, so for every payload:

    K_I = K_I,model k_model / k,    K_P = K_P,model k_model / k + (D_model − D) / k

For the model's own motor the gains are the model's, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from evarobot_lowlevel.calibration.electrical import ArmatureValues
from evarobot_lowlevel.calibration.fit import Calibration, model_armature, model_torque

if TYPE_CHECKING:
    from evarobot_lowlevel.sim.params import Scenario


@dataclasses.dataclass(frozen=True)
class WheelDrive:
    """A wheel's response to its voltage: torque per volt k (N m/V) and total damping D (N m s/rad)."""

    torque_per_volt_nm_per_v: float
    damping_nm_s_per_rad: float


def keep_poles(kp_v_s_per_rad: float, ki_v_per_rad: float, model: WheelDrive,
               calibrated: WheelDrive) -> tuple[float, float]:
    """(K_P, K_I) that give the calibrated drive the closed-loop poles the model's gains give the model's."""
    ratio = model.torque_per_volt_nm_per_v / calibrated.torque_per_volt_nm_per_v
    kp = kp_v_s_per_rad * ratio + (model.damping_nm_s_per_rad - calibrated.damping_nm_s_per_rad) \
        / calibrated.torque_per_volt_nm_per_v
    return kp, ki_v_per_rad * ratio


def drive(torque_scale_nm_per_a: float, armature: ArmatureValues, viscous_nm_s_per_rad: float) -> WheelDrive:
    """k = s / R_a and D = k η K_b + b of a wheel."""
    k = torque_scale_nm_per_a / armature.resistance_ohm
    return WheelDrive(k, k * armature.emf_v_s_per_rad + viscous_nm_s_per_rad)


def model_drive(model: Scenario) -> WheelDrive:
    """A model's wheel drive (both wheels alike: the model has one motor)."""
    torque = model_torque(model, per_volt=False)
    return drive(torque.scale, model_armature(model), torque.viscous_nm_s_per_rad)


def calibrated_drives(cal: Calibration) -> tuple[WheelDrive, WheelDrive] | None:
    """(left, right) calibrated wheel drives; R_a and η K_b are the model's where the armature was not
    fitted; None without a torque fit."""
    if not cal.torque:
        return None
    drives = []
    for i, torque in enumerate(cal.torque):
        if torque.per_volt:  # fitted as k and D directly
            drives.append(WheelDrive(torque.value.scale, torque.value.viscous_nm_s_per_rad))
            continue
        arm = cal.armature[i].value if cal.armature else model_armature(cal.model)
        drives.append(drive(torque.value.scale, arm, torque.value.viscous_nm_s_per_rad))
    return drives[0], drives[1]


def calibrated_gains(cal: Calibration) -> dict[str, float]:
    """controller.* gains (left, right) re-derived for the calibrated wheels by keep_poles; {} without a torque
    fit or when a fitted torque per volt is not a positive number (no loop to keep)."""
    drives = calibrated_drives(cal)
    if drives is None or not all(math.isfinite(d.torque_per_volt_nm_per_v) and d.torque_per_volt_nm_per_v > 0.0
                                 and math.isfinite(d.damping_nm_s_per_rad) for d in drives):
        return {}
    pi, model = cal.model.controller, model_drive(cal.model)
    out: dict[str, float] = {}
    for side, wheel in zip(('left', 'right'), drives):
        kp, ki = keep_poles(getattr(pi, f'kp_{side}_v_s_per_rad'), getattr(pi, f'ki_{side}_v_per_rad'), model, wheel)
        out[f'kp_{side}_v_s_per_rad'], out[f'ki_{side}_v_per_rad'] = kp, ki
    return out
