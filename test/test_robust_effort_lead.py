"""The measured torques' lead in the robust estimator's block integrals (`estimator.robust.effort_lead_s`).

The plant holds each voltage over the control period and the driver samples the current at the update; the
current relaxes exponentially in between, so the trapezoid rule on its samples is the integral of the samples
taken `effort_lead_s` later (`estimation.model.effort_lead_s`). The reference instruments read that shift as
a few parts in 10^4 of the mass: noise-free, with the excitation on, the payload comes out 0.006-0.012 kg low.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from evarobot_lowlevel.estimation.model import effort_lead_s
from evarobot_lowlevel.model.params import MotorParams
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


@pytest.mark.timeout(300)
def test_the_lead_removes_the_mass_bias_the_instruments_read_from_the_shift() -> None:
    """Noise-free, excitation always, 9 kg: 0.008 kg or more low with the trapezoid alone, within 0.004 kg
    with the lead (the rest is the plant's own discretisation, payload-independent)."""
    lead = effort_lead_s(MotorParams(), 0.001)
    errors = {}
    for value in (0.0, lead):
        sc = Scenario().with_overrides({'disturbance.std_nm': 0.0, 'trajectory.excitation': 'always',
                                        'payload.mass_kg': 9.0, 'sim.duration_s': 30.0,
                                        'estimator.robust.effort_lead_s': value})
        log = simulate(sc, log_steps=False)
        est = log.estimates
        late = est.time_s >= 20.0
        errors[value] = est.payload_kg[late] - truth_at(log.true_inertia, est.time_s[late])
    assert np.all(errors[0.0] < -0.008)
    assert np.max(np.abs(errors[lead])) < 0.004
