"""The best-case oracle of bench/bench_robust_bound.py: its error scale and its pass share are what they claim."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.sim.params import Scenario

BENCH = Path(__file__).resolve().parents[1] / 'bench'


@pytest.fixture(scope='module')
def bound():
    """The bench module, imported from its file (bench/ is no package)."""
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location('bench_robust_bound', BENCH / 'bench_robust_bound.py')
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCH))


def test_the_oracle_error_has_the_cramer_rao_spread_and_is_scored_at_every_log_sample(bound):
    """Alternating +-a over 10 ms holds: std = sigma_f / sqrt(n a^2); scored at one sample, a tolerance of
    1.96 std passes 95 % of draws; scored over 5 s of samples it passes fewer; huge / tiny tolerances 100 / 0 %."""
    end_s = np.arange(1, 1001) * 0.01
    accel = np.where(np.arange(1000) % 2 == 0, 0.15, -0.15)
    sigma_f = 0.8
    rng = np.random.default_rng(3)
    std, share_one = bound.best_case(end_s, accel, sigma_f, 0.0, 10.0, 1.96 * sigma_f / np.sqrt(1000 * 0.15**2),
                                     4000, rng)
    assert std == pytest.approx(sigma_f / np.sqrt(1000 * 0.15**2))
    assert share_one == pytest.approx(0.95, abs=0.015)
    std5, share_path = bound.best_case(end_s, accel, sigma_f, 0.0, 5.0, 1.96 * std, 2000, rng)
    assert std5 == pytest.approx(std * np.sqrt(2.0), rel=1e-3)
    assert share_path < 0.9  # 1.96 std at 10 s is 1.39 std at 5 s, where scoring starts
    assert bound.best_case(end_s, accel, sigma_f, 0.0, 5.0, 100.0, 50, rng)[1] == 1.0
    assert bound.best_case(end_s, accel, sigma_f, 0.0, 5.0, 1e-6, 50, rng)[1] == 0.0
    # Data before start_s are not the oracle's: from 5 s on it holds half of them.
    assert bound.best_case(end_s, accel, sigma_f, 5.0, 10.0, 1.0, 10, rng)[0] == pytest.approx(std5, rel=1e-3)


def test_hold_accelerations_are_the_true_body_acceleration_over_each_hold(bound):
    """50 ms holds on a 3 s run: hold ends every 50 ms, mean accelerations integrate back to the true speed."""
    sc = Scenario().with_overrides({'sim.duration_s': 3.0, 'disturbance.sample_time_s': 0.05,
                                    'disturbance.std_nm': 0.1})
    end_s, accel, sigma_f = bound.hold_accelerations(sc)
    assert np.allclose(np.diff(end_s), 0.05)
    assert len(end_s) == 60
    assert sigma_f == pytest.approx(np.sqrt(2.0) * 0.1 / sc.robot.wheel_radius_m)
    from evarobot_lowlevel.sim.run import simulate
    v = simulate(sc).true_state[:, 3]
    assert np.cumsum(accel * 0.05)[-1] == pytest.approx(v[3000] - v[0], abs=1e-12)
    assert np.max(np.abs(accel)) > 0.05  # the eight's start accelerates the body
