"""Batch mode: the same robots as single runs, in parallel."""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import summarise


@pytest.mark.parametrize('overrides', [{'estimator.mode': 'robust'}, {'estimator.mode': 'paper'},
                                       {'controller.feedforward': 'adaptive'}])
def test_batch_equals_single_runs(overrides: dict) -> None:
    scenarios = [Scenario().with_overrides({'payload.mass_kg': p, 'disturbance.seed': s, 'sim.duration_s': 4.0,
                                            **overrides}) for p, s in ((0.0, 1), (7.0, 2), (10.0, 3))]
    batch = simulate_batch(scenarios, log_rate_hz=50.0)
    for i, sc in enumerate(scenarios):
        single = simulate(sc)
        est = batch.estimates[i]
        for name in ('payload_kg', 'mass_std_kg', 'inertia_kg_m2', 'inertia_std_kg_m2'):
            got, want = getattr(est, name), getattr(single.estimates, name)
            if name.endswith('_std_kg') or name.endswith('_std_kg_m2'):
                # The published stds come from the snapshots through kernels whose machine code depends on
                # the order they are compiled in: a fresh process and one that loads the cache differ in
                # the last bits (the loop's results do not; test_excitation.py).
                np.testing.assert_allclose(got, want, rtol=1e-12, atol=0.0, equal_nan=True, err_msg=name)
            elif 'controller.feedforward' in overrides:
                # Batch mode's loop links the feed's kernels, called, not inlined: once, with the cache
                # filled by three processes side by side (a CI run), its estimates came out 1e-13 apart.
                np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9, equal_nan=True, err_msg=name)
            else:  # bit for bit
                assert np.array_equal(got, want, equal_nan=True), name
        summary = summarise(single, sc.motor.supply_voltage_v)
        assert batch.tracking_rms_m[i] == pytest.approx(summary['tracking_rms_m'], rel=1e-9)
        assert batch.tracking_max_m[i] == pytest.approx(summary['tracking_max_m'], rel=1e-9)
    slow = simulate_batch(scenarios[:1], log_rate_hz=10.0).estimates[0]
    assert np.allclose(slow.payload_kg, batch.estimates[0].payload_kg[::5])


def test_batch_refuses_robots_that_do_not_share_the_loop() -> None:
    a = Scenario()
    b = Scenario().with_overrides({'controller.kp_left_v_s_per_rad': 10.0})
    with pytest.raises(ParameterError, match='share the controller'):
        simulate_batch([a, b])


@pytest.mark.parametrize('override', [{'robot.wheel_radius_m': 0.09}, {'robot.wheel_separation_m': 0.33},
                                      {'motor.resistance_ohm': 0.8}])
def test_batch_refuses_robots_whose_model_differs(override: dict) -> None:
    # The kernel holds one copy of the model's constants: a second model would run with the first's.
    with pytest.raises(ParameterError, match='share the controller constants'):
        simulate_batch([Scenario(), Scenario().with_overrides(override)])


def test_batch_takes_robots_whose_plant_alone_differs() -> None:
    # A plant that is not the model is per robot (the model, which the loop uses, is the same).
    a = Scenario().with_overrides({'sim.duration_s': 0.01})
    b = a.with_overrides({'plant.right.wheel_radius_m': 0.085})
    assert len(simulate_batch([a, b]).estimates) == 2
