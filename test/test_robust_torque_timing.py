"""The torques' timing in the robust estimator's block integrals.

The measured torques' lead (`estimator.robust.effort_lead_s`): the plant holds each voltage over the control
period and the driver samples the current at the update; the current relaxes exponentially in between, so the
trapezoid rule on its samples is the integral of the samples taken `effort_lead_s` later
(`estimation.model.effort_lead_s`). The reference instruments read that shift as a few parts in 10^4 of the
mass: noise-free, with the excitation on, the payload comes out 0.006-0.012 kg low.

The current's lag behind the torques formed from the voltage (no effort): the formed torque leaves out eq. 1's
L di/dt, so the current lags it by L/R (1.16 ms for the simulated motor), which the instruments read as
payload (0.14 kg high at 9 kg, noise-free, excitation on). The estimator takes L/R times the change of the
formed torque off each interval (RC_VOLTAGE_LAG, the model's L and R).

The trapezoid rule's curvature (`estimator.robust.curvature_correction`): at 100 Hz samples the rule shrinks the
excitation's 2-4 Hz by (2 pi f h)^2 / 12 in the regressors and not in the velocity change they explain.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from evarobot_lowlevel.estimation.model import EstimatorModel, effort_lead_s, robust_constants
from evarobot_lowlevel.estimation.robust.layout import RC_VOLTAGE_LAG
from evarobot_lowlevel.model.params import MotorParams, RobotParams
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import truth_at


@pytest.mark.timeout(30)
@pytest.mark.parametrize('inductance_h', [0.00072, 0.0002, 0.01])
def test_the_lead_makes_the_trapezoid_the_exact_integral_of_a_relaxing_current(inductance_h: float) -> None:
    """Over one held-voltage period, trapezoid + lead (i_end - i_start) is the exponential's integral."""
    motor = dataclasses.replace(MotorParams(), inductance_h=inductance_h)
    h = 0.001
    rate = motor.resistance_ohm / inductance_h
    lead = effort_lead_s(motor, h)
    for i_start, i_inf in ((0.0, 2.0), (3.0, -1.0), (1.5, 1.4)):
        exact = i_inf * h + (i_start - i_inf) * (1.0 - math.exp(-rate * h)) / rate
        i_end = i_inf + (i_start - i_inf) * math.exp(-rate * h)
        trapezoid = 0.5 * h * (i_start + i_end)
        assert trapezoid + lead * (i_end - i_start) == pytest.approx(exact, rel=1e-12, abs=1e-15)
        assert abs(trapezoid - exact) > 1e-3 * h * abs(i_end - i_start)  # the rule alone misses it
    if rate * h < 1.0:  # the first-order form h^2 R / (12 L) within a few per cent
        assert lead == pytest.approx(h * h * motor.resistance_ohm / (12.0 * inductance_h), rel=0.07)
    assert effort_lead_s(motor, 0.0) == 0.0


def _errors_from_20_s(overrides: dict) -> np.ndarray:
    """Payload errors (kg) from 20 s of a noise-free 30 s run with the excitation always on, 9 kg."""
    sc = Scenario().with_overrides({'disturbance.std_nm': 0.0, 'trajectory.excitation': 'always',
                                    'payload.mass_kg': 9.0, 'sim.duration_s': 30.0, **overrides})
    log = simulate(sc, log_steps=False)
    est = log.estimates
    late = est.time_s >= 20.0
    return est.payload_kg[late] - truth_at(log.true_inertia, est.time_s[late])


@pytest.mark.timeout(300)
def test_the_lead_removes_the_mass_bias_the_instruments_read_from_the_shift() -> None:
    """Noise-free, excitation always, 9 kg: 0.008 kg or more low with the trapezoid alone, within 0.004 kg
    with the lead (the rest is the plant's own discretisation, payload-independent)."""
    lead = effort_lead_s(MotorParams(), 0.001)
    assert np.all(_errors_from_20_s({'estimator.robust.effort_lead_s': 0.0}) < -0.008)
    assert np.max(np.abs(_errors_from_20_s({'estimator.robust.effort_lead_s': lead}))) < 0.004


@pytest.mark.timeout(30)
@pytest.mark.parametrize('inductance_h', [0.00072, 0.0002, 0.01])
def test_the_lag_makes_the_formed_torque_the_integral_of_the_relaxing_current(inductance_h: float) -> None:
    """Over a held-voltage period at a held wheel speed: h tau_formed - (L/R) (tau_end - tau_start) is the
    integral of eta K_t i exactly, and the formed torque alone misses it."""
    motor = dataclasses.replace(MotorParams(), inductance_h=inductance_h)
    model = EstimatorModel.build(motor, RobotParams(), 0.001)
    assert model.voltage_lag_s == pytest.approx(inductance_h / motor.resistance_ohm, rel=1e-15)
    rate = 1.0 / model.voltage_lag_s
    h = 0.001
    for volts, wheel_rad_s, i_start in ((6.0, 2.0, 0.0), (-3.0, 1.0, 2.5), (2.0, -4.0, 1.0)):
        tau_inf = model.torque_from_voltage(volts, wheel_rad_s)
        i_inf = tau_inf / model.torque_per_a
        i_end = i_inf + (i_start - i_inf) * math.exp(-rate * h)
        exact = model.torque_per_a * (i_inf * h + (i_start - i_inf) * (1.0 - math.exp(-rate * h)) / rate)
        change = model.torque_per_a * (i_end - i_start)
        assert h * tau_inf - model.voltage_lag_s * change == pytest.approx(exact, rel=1e-12, abs=1e-15)
        assert abs(h * tau_inf - exact) > 1e-3 * abs(change) * h  # the formed torque alone misses it
    assert robust_constants(Scenario().estimator, model)[RC_VOLTAGE_LAG] == model.voltage_lag_s
    assert dataclasses.replace(model, inductance_h=0.0).voltage_lag_s == 0.0


@pytest.mark.timeout(300)
def test_the_lag_removes_the_mass_bias_of_the_voltage_formed_torques() -> None:
    """Noise-free, no effort, excitation always, 9 kg: within 0.02 kg from 20 s, as close as the measured
    torques come; 0.1 kg or more high with the model's inductance at its floor (no lag taken off, the plant's
    inductance kept)."""
    formed = _errors_from_20_s({'joint_states.effort': False})
    assert np.max(np.abs(formed)) < 0.02, formed[-1]
    assert np.max(np.abs(formed - _errors_from_20_s({}))) < 0.03
    no_lag = _errors_from_20_s({'joint_states.effort': False, 'motor.inductance_h': 1e-7,
                                'plant.motor.inductance_h': MotorParams().inductance_h})
    assert np.all(no_lag > 0.1), no_lag.min()


@pytest.mark.timeout(300)
def test_the_curvature_correction_removes_the_bias_of_the_trapezoid_at_100_hz() -> None:
    """Noise-free, excitation always, 9 kg, joint_states at 100 Hz: the trapezoid rule alone shrinks the
    excitation in the regressors and reads it as a lighter payload (0.04 kg or more low from 20 s); with
    `estimator.robust.curvature_correction` within 0.025 kg; at 1 kHz it moves the estimate by under 0.002 kg."""
    key = 'estimator.robust.curvature_correction'
    rate = {'joint_states.rate_hz': 100.0}
    alone = _errors_from_20_s({**rate, key: False})
    corrected = _errors_from_20_s({**rate, key: True})
    print(f'\n100 Hz: trapezoid {alone.min():+.4f}..{alone.max():+.4f} kg, corrected '
          f'{corrected.min():+.4f}..{corrected.max():+.4f} kg')
    assert np.all(alone < -0.04), alone.max()
    assert np.max(np.abs(corrected)) < 0.025, corrected
    at_1_khz = _errors_from_20_s({key: True}) - _errors_from_20_s({key: False})
    assert np.max(np.abs(at_1_khz)) < 0.002 and np.any(at_1_khz != 0.0)  # (2 pi f h)^2 / 12 is 100 x smaller
