"""The reference-instrument oracle of bench/bench_robust_bound.py: its spread is its stated formula, it is
scored at every log sample, and its data are the run's own holds."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.model.disturbance import DisturbanceSource
from evarobot_lowlevel.sim.params import Scenario

BENCH = Path(__file__).resolve().parents[1] / 'bench'


@pytest.fixture(scope='module')
def bound():
    """The bench module, imported from its file (bench/ is no package)."""
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location('bench_robust_bound', BENCH / 'bench_robust_bound.py')
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # its dataclasses look their module up
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCH))


def synthetic(bound, rng: np.random.Generator, n: int, sigma_f: float, mass_kg: float):
    """Holds of 10 ms: the reference's acceleration a slow sine, the body's that plus what the held force
    does to it (so a correlates with f, as in the closed loop), f white with std sigma_f."""
    end_s = np.arange(1, n + 1) * 0.01
    z = 0.15 * np.sin(2 * np.pi * end_s / 7.0)
    f = sigma_f * rng.standard_normal(n)
    a = z + f / mass_kg + 0.02 * rng.standard_normal(n)
    return bound.Holds(end_s, z, a, f, sigma_f)


@pytest.mark.timeout(60)
def test_the_oracle_spread_over_many_draws_is_its_stated_formula_where_least_squares_on_a_is_not(bound):
    """2000 draws of 2000 holds: the oracle's error has mean 0 and the std it states, each within what 2000
    draws resolve (4 standard errors); least squares on the measured a is biased (a holds f) and states a
    spread under the IV's."""
    rng = np.random.default_rng(30)
    draws, n, sigma_f, mass_kg = 2000, 2000, 1.0, 25.0
    times = np.array([5.0, 20.0])
    errs, spreads, ls_errs, ls_spreads = [], [], [], []
    for _ in range(draws):
        h = synthetic(bound, rng, n, sigma_f, mass_kg)
        err, spread = bound.oracle(h, 0.0, times)
        errs.append(err)
        spreads.append(spread)
        ls_errs.append(-np.sum(h.a * h.f) / np.sum(h.a * h.a))
        ls_spreads.append(sigma_f / np.sqrt(np.sum(h.a * h.a)))
    errs, spreads = np.array(errs), np.array(spreads)
    for k in range(len(times)):
        stated = np.sqrt(np.mean(spreads[:, k] ** 2))
        assert abs(np.mean(errs[:, k])) < 4 * stated / np.sqrt(draws)
        assert np.std(errs[:, k]) == pytest.approx(stated, rel=4 / np.sqrt(2 * draws))
    assert spreads[0, 0] == pytest.approx(spreads[0, 1] * 2.0, rel=0.1)  # a quarter of the holds at 5 s
    assert abs(np.mean(ls_errs)) > 10 * np.std(ls_errs) / np.sqrt(draws)
    assert np.mean(ls_spreads) < 0.95 * np.std(errs[:, 1])


@pytest.mark.timeout(30)
def test_the_oracle_fits_the_holds_from_its_start_that_have_ended_by_each_time(bound):
    """From 5 s: nothing before the first hold after 5 s has ended; at 7 s exactly the holds 5.01-7.00 s."""
    rng = np.random.default_rng(1)
    h = synthetic(bound, rng, 1000, 0.5, 20.0)
    err, spread = bound.oracle(h, 5.0, np.array([4.9, 5.005, 7.0]))
    assert np.isnan(err[:2]).all() and np.isnan(spread[:2]).all()
    used = (h.end_s > 5.0 + 1e-9) & (h.end_s <= 7.0 + 1e-9)
    assert used.sum() == 200
    z, a, f = h.z[used], h.a[used], h.f[used]
    assert err[2] == pytest.approx(-np.sum(z * f) / np.sum(z * a), rel=1e-12)
    assert spread[2] == pytest.approx(0.5 * np.sqrt(np.sum(z * z)) / abs(np.sum(z * a)), rel=1e-12)


@pytest.mark.timeout(30)
def test_a_run_is_scored_at_every_log_sample_from_where_scoring_starts(bound):
    """One 0.1 s sample over the tolerance anywhere in the scored span fails the run; before it or after
    its end it does not count."""
    times = np.arange(601) * 0.1
    for k in range(200, 601):
        err = np.zeros(601)
        err[k] = 0.51
        assert not bound.within(err, times, 20.0, 0.5), k
    err = np.zeros(601)
    err[199] = 5.0
    assert bound.within(err, times, 20.0, 0.5)
    err[600] = -0.51
    assert not bound.within(err, times, 20.0, 0.5)
    assert bound.within(err, times, 20.0, 0.5, until_s=59.95)


@pytest.mark.timeout(120)
def test_the_holds_are_the_runs_own_accelerations_reference_and_held_force(bound):
    """A 3 s run at 0.1 N m: the held force is the seed's, the accelerations integrate back to the true and
    the reference's speed, and the body's acceleration follows the same hold's force (not the next one's)."""
    sc = Scenario().with_overrides({'sim.duration_s': 3.0, 'disturbance.std_nm': 0.1, 'disturbance.seed': 7})
    h = bound.holds(sc)
    assert len(h.end_s) == 300 and np.allclose(np.diff(h.end_s), 0.01)
    tau = DisturbanceSource(sc.disturbance).for_duration(3.0)[:300]
    r = sc.robot.wheel_radius_m
    assert np.array_equal(h.f, (tau[:, 0] + tau[:, 1]) / r)
    assert h.sigma_f == pytest.approx(np.sqrt(2.0) * 0.1 / r)
    from evarobot_lowlevel.sim.run import simulate
    from evarobot_lowlevel.trajectory import Trajectory
    v = simulate(sc).true_state[:, 3]
    assert np.sum(h.a * 0.01) == pytest.approx(v[3000] - v[0], abs=1e-12)
    traj = Trajectory(sc.trajectory)
    assert np.sum(h.z * 0.01) == pytest.approx(traj.at(3.0)[3] - traj.at(0.0)[3], abs=1e-12)
    assert np.corrcoef(h.a - h.z, h.f)[0, 1] > 0.5
    assert abs(np.corrcoef(h.a[:-1] - h.z[:-1], h.f[1:])[0, 1]) < 0.2


@pytest.mark.timeout(120)
def test_with_the_excitation_on_the_instrument_is_the_commanded_speed_with_it(bound):
    """A 3 s run with the excitation always on: z integrates to the commanded speed's change, and it holds
    the excitation (it differs from the trajectory's own acceleration by more than the excitation's size)."""
    sc = Scenario().with_overrides({'sim.duration_s': 3.0, 'trajectory.excitation': 'always', 'disturbance.seed': 7})
    h = bound.holds(sc)
    from evarobot_lowlevel.sim.run import simulate
    from evarobot_lowlevel.trajectory import Trajectory
    cmd = simulate(sc).cmd_vel[:, 0]
    assert np.sum(h.z * 0.01) == pytest.approx(cmd[3000] - cmd[0], abs=1e-12)
    plain = np.diff([Trajectory(sc.trajectory).at(t)[3] for t in np.arange(301) * 0.01]) / 0.01
    assert np.max(np.abs(h.z - plain)) > 0.3  # the excitation's accelerations reach 0.93 m/s^2
