"""Estimator targets of the core issue, on the offline loop, plus the streaming interface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evarobot_lowlevel.estimation.estimator import Estimator
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

PAYLOADS = (0.0, 5.0, 10.0)
SEEDS = range(5)


def _run(payload: float, mode: str, **overrides: object):
    scenario = Scenario().with_overrides({'payload.mass_kg': payload, 'estimator.mode': mode, **overrides})
    return scenario, simulate(scenario, log_steps=False)


@pytest.mark.parametrize('payload', [0.0, 10.0])
def test_paper_mode_noise_free_meets_targets(payload: float) -> None:
    scenario, log = _run(payload, 'paper', **{'disturbance.std_nm': 0.0})
    props = scenario.plant().mass_properties()
    est = log.estimates
    assert abs(est.payload_kg[-1] - payload) <= 0.1
    assert abs(est.inertia_kg_m2[-1] / props.inertia_p_kg_m2 - 1.0) <= 0.02
    # d is 0 for the bare robot: +-10 % of the 10 kg case's d there (1 mm would also do).
    assert abs(est.d_m[-1] - props.d_m) <= 0.1 * max(abs(props.d_m), 0.0214)


@pytest.mark.parametrize('payload', [0.0, 10.0])
def test_noise_free_tracking_within_1cm(payload: float) -> None:
    scenario = Scenario().with_overrides({'payload.mass_kg': payload, 'disturbance.std_nm': 0.0,
                                          'estimator.mode': 'paper'})
    log = simulate(scenario)
    err = np.hypot(*(log.true_state[:, :2] - log.ref_pose[:, :2]).T)
    assert math.sqrt(np.mean(err**2)) <= 0.01


def test_robust_mode_meets_targets_under_default_disturbance() -> None:
    inside, total = 0, 0
    for payload in PAYLOADS:
        for seed in SEEDS:
            scenario, log = _run(payload, 'robust', **{'disturbance.seed': seed})
            est = log.estimates
            props = scenario.plant().mass_properties()
            late = est.time_s >= 20.0
            assert np.max(np.abs(est.payload_kg[late] - payload)) <= 0.5, (payload, seed)
            assert abs(est.inertia_kg_m2[-1] / props.inertia_p_kg_m2 - 1.0) <= 0.2, (payload, seed)
            inside += abs(est.payload_kg[-1] - payload) <= 1.96 * est.mass_std_kg[-1]
            total += 1
            for values in (est.payload_kg, est.mass_kg, est.inertia_kg_m2, est.mass_std_kg):
                assert np.all(np.isfinite(values)) and np.all(values >= 0.0)
    # 95 % intervals: at least 13 of 15 (an honest interval misses 3 or more in 3.6 % of such sets; the
    # time-coverage over 100 seeds is in bench/bench_robust.py)
    assert inside >= 13


def test_paper_mode_fails_under_the_same_disturbance() -> None:
    # The point of the robust mode: plain RLS is biased by the closed loop (docs/model.md).
    _, log = _run(10.0, 'paper', **{'disturbance.seed': 0})
    assert abs(log.estimates.payload_kg[-1] - 10.0) > 2.0


def test_streaming_estimator_reproduces_the_offline_loop() -> None:
    scenario = Scenario().with_overrides({'payload.mass_kg': 10.0, 'sim.duration_s': 5.0})
    log = simulate(scenario)
    est = Estimator(scenario.estimator, scenario.estimator_model())
    for k in range(len(log.time_s)):
        est.update(*log.joint_vel_rad_s[k], *log.joint_effort_nm[k], *log.cmd_vel[k])
    final = est.estimate()
    assert final.payload_kg == pytest.approx(log.estimates.payload_kg[-1], abs=1e-9)
    assert final.inertia_kg_m2 == pytest.approx(log.estimates.inertia_kg_m2[-1], rel=1e-9)


@pytest.mark.parametrize('mode', ['paper', 'robust'])
def test_nonfinite_samples_are_rejected_and_never_reach_the_output(mode: str) -> None:
    scenario = Scenario().with_overrides({'estimator.mode': mode})
    est = Estimator(scenario.estimator, scenario.estimator_model())
    assert est.update(math.nan, 1.0, 0.1, 0.1, 1.0, 0.0) is False
    assert est.update(1.0, 1.0, math.inf, 0.1, 1.0, 0.0) is False
    for _ in range(100):
        assert est.update(10.0, 10.0, 0.5, 0.5, 0.86, 0.0)
    out = est.estimate()
    assert out.rejected == 2 and out.samples == 100
    for value in (out.mass_kg, out.payload_kg, out.inertia_kg_m2, out.d_m, out.mass_std_kg):
        assert math.isfinite(value)
    assert out.mass_kg > 0 and out.payload_kg >= 0


def test_unexcited_trajectory_does_not_wind_up_and_says_so() -> None:
    # A straight line at constant speed excites neither the mass nor the inertia.
    scenario, log = _run(10.0, 'robust', **{'trajectory.kind': 'line', 'sim.duration_s': 30.0})
    est = log.estimates
    for values in (est.payload_kg, est.inertia_kg_m2, est.mass_std_kg, est.inertia_std_kg_m2):
        assert np.all(np.isfinite(values))
    assert np.all(est.inertia_kg_m2 < 10.0) and np.all(est.payload_kg <= 50.0)
    assert est.excitation[-1] < 1.0  # reported as not excited
    assert est.inertia_std_kg_m2[-1] > 0.05  # and not sure of J_t
