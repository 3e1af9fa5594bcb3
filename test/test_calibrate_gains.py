"""PI gains re-derived for a calibrated motor (calibration/gains.py): the model's own motor gives the model's
gains bit for bit, and a weaker drive with the re-derived gains tracks the reference like the nominal robot,
where the nominal gains leave it 1.28x behind."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from evarobot_lowlevel.calibration.electrical import ArmatureFit
from evarobot_lowlevel.calibration.fit import Calibration, model_armature, model_torque
from evarobot_lowlevel.calibration.gains import calibrated_gains, keep_poles, model_drive
from evarobot_lowlevel.calibration.mechanical import TorqueFit
from evarobot_lowlevel.calibration.output import params_yaml
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario

NOMINAL = Scenario()
M = NOMINAL.motor
WEAKER = {'resistance_ohm': 1.25 * M.resistance_ohm, 'torque_constant_nm_per_a': 0.9 * M.torque_constant_nm_per_a,
          'viscous_friction_nm_s_per_rad': 2.0 * M.viscous_friction_nm_s_per_rad}
EMPTY = np.zeros(0)


def _calibration(model: Scenario, per_volt: bool) -> Calibration:
    """A calibration whose fitted values are exactly the model's (left and right alike)."""
    torque = model_torque(model, per_volt)
    fits = [TorqueFit(w, per_volt, torque, torque, 0, EMPTY, EMPTY, EMPTY) for w in ('left', 'right')]
    arm = None if per_volt else [ArmatureFit(w, model_armature(model), model_armature(model), 0, EMPTY, EMPTY, EMPTY)
                                 for w in ('left', 'right')]
    return Calibration(('none',), model, arm, fits, None, (), 0.0, 0.0)


@pytest.mark.timeout(30)
@pytest.mark.parametrize('per_volt', [False, True])
@pytest.mark.parametrize('model', [{}, {'controller.kp_left_v_s_per_rad': 9.5, 'controller.ki_right_v_per_rad': 41.0,
                                        'motor.resistance_ohm': 0.7}])
def test_the_models_motor_gives_the_models_gains_bit_for_bit(per_volt: bool, model: dict[str, float]) -> None:
    sc = NOMINAL.with_overrides(model)
    gains = calibrated_gains(_calibration(sc, per_volt))
    pi = sc.controller
    assert gains == {'kp_left_v_s_per_rad': pi.kp_left_v_s_per_rad, 'ki_left_v_per_rad': pi.ki_left_v_per_rad,
                     'kp_right_v_s_per_rad': pi.kp_right_v_s_per_rad, 'ki_right_v_per_rad': pi.ki_right_v_per_rad}
    assert NOMINAL.controller.kp_left_v_s_per_rad == 14.70 and NOMINAL.controller.ki_left_v_per_rad == 70.25


@pytest.mark.timeout(120)
def test_a_weaker_drive_with_the_rederived_gains_tracks_like_the_nominal_robot() -> None:
    weak = NOMINAL.with_overrides({f'motor.{k}': v for k, v in WEAKER.items()})  # the model equal to the robot
    pi = NOMINAL.controller
    kp, ki = keep_poles(pi.kp_left_v_s_per_rad, pi.ki_left_v_per_rad, model_drive(NOMINAL), model_drive(weak))
    gains = {f'controller.{k}_{side}_{unit}': v for side in ('left', 'right')
             for k, unit, v in (('kp', 'v_s_per_rad', kp), ('ki', 'v_per_rad', ki))}
    assert kp > 1.3 * pi.kp_left_v_s_per_rad and ki > 1.3 * pi.ki_left_v_per_rad  # torque per volt 0.72x
    run = {'payload.mass_kg': 5.0, 'disturbance.seed': 6101}  # the paper's 60 s eight
    rms = [float(simulate_batch([sc.with_overrides(run)]).tracking_rms_m[0])
           for sc in (NOMINAL, weak, weak.with_overrides(gains))]
    nominal_gains, rederived = rms[1] / rms[0], rms[2] / rms[0]
    assert nominal_gains > 1.2, rms  # the weaker drive's speed lag with the nominal gains
    assert rederived < 1.05, rms


@pytest.mark.timeout(30)
@pytest.mark.parametrize('scale', [0.0, -0.1, float('nan')])
def test_no_gains_from_a_drive_without_torque_per_volt(scale: float) -> None:
    cal = _calibration(NOMINAL, per_volt=True)
    bad = dataclasses.replace(cal.torque[0], value=dataclasses.replace(cal.torque[0].value, scale=scale))
    cal = dataclasses.replace(cal, torque=[bad, cal.torque[1]])
    assert calibrated_gains(cal) == {}
    assert 'controller:' not in params_yaml(cal)
    assert calibrated_gains(_calibration(NOMINAL, per_volt=True))  # the same calibration, sound: gains
