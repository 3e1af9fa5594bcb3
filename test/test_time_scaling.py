"""References the robot can follow: checks against limits and motors, time scaling, the warning with off."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import PYTHON, ROOT
from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.trajectory import Trajectory, TrajectoryParams, trajectory_constants, velocities
from evarobot_lowlevel.trajectory.scaling import scaled_trajectory


def test_stretch_keeps_the_path_and_slows_the_time() -> None:
    base, slow = Trajectory(TrajectoryParams()), Trajectory(TrajectoryParams(), 1.7)
    for t in (0.0, 3.3, 17.0, 41.2):
        x, y, yaw, v, w = base.at(t)
        xs, ys, yaws, vs, ws = slow.at(1.7 * t)
        assert (xs, ys, yaws) == pytest.approx((x, y, yaw), abs=1e-12)
        assert (vs, ws) == pytest.approx((v / 1.7, w / 1.7), rel=1e-12)
    assert Trajectory(TrajectoryParams(), 1.0).at(12.3) == base.at(12.3)  # exactly unchanged


@pytest.mark.parametrize('kind', ['eight', 'circle', 'line'])
def test_velocities_in_one_call_are_the_streaming_reference_sample_by_sample(kind: str) -> None:
    """The reference check samples a lap with `velocities`; it must be `Trajectory.at` exactly."""
    params = TrajectoryParams(kind=kind, period_s=45.0)
    times = np.linspace(-0.5, 50.0, 777)
    rows = velocities(times, trajectory_constants(params, 1.3))
    slow = Trajectory(params, 1.3)
    assert rows.shape == (777, 2)
    assert np.array_equal(rows, np.array([slow.at(t)[3:] for t in times]))


def test_feasible_reference_is_left_alone() -> None:
    for ov in ({}, {'trajectory.period_s': 45.0}, {'payload.mass_kg': 15.0}):
        traj, check = scaled_trajectory(Scenario().with_overrides(ov))
        assert check.stretch == 1.0 and not check.problems and traj.time_stretch == 1.0


@pytest.mark.parametrize(('overrides', 'binding'), [
    ({'trajectory.period_s': 30.0}, 'v 2.81 m/s against the limit 2 m/s'),
    ({'motor.gear_ratio': 51.0}, 'wheel voltage'),
])
def test_infeasible_reference_is_slowed_until_feasible(overrides: dict, binding: str) -> None:
    sc = Scenario().with_overrides(overrides)
    traj, check = scaled_trajectory(sc)
    assert check.stretch > 1.0 and check.feasible
    assert binding in check.message()
    again = scaled_trajectory(sc.with_overrides({'trajectory.period_s': sc.trajectory.period_s * check.stretch}))[1]
    assert again.stretch == pytest.approx(1.0, abs=0.01)  # the slowed reference is (just) feasible
    off = scaled_trajectory(sc.with_overrides({'trajectory.time_scaling': 'off'}))[1]
    assert off.stretch == 1.0 and not off.feasible and 'cannot be followed' in off.message()


def test_no_stretch_can_fix_it_gives_a_parameter_error() -> None:
    sc = Scenario().with_overrides({'limits.linear_max_velocity_mps': 0.001, 'trajectory.speed_mps': 5.0,
                                    'trajectory.kind': 'line'})
    with pytest.raises(ParameterError, match='trajectory.time_scaling = auto cannot make the reference feasible'):
        scaled_trajectory(sc)


@pytest.mark.parametrize('overrides', [{'trajectory.period_s': 30.0}, {'motor.gear_ratio': 51.0}])
@pytest.mark.parametrize('feedforward', ['none', 'adaptive'])
def test_scaled_reference_is_tracked_within_2cm(overrides: dict, feedforward: str) -> None:
    for payload in (0.0, 10.0):  # the stretch depends on the payload: one batch each
        scs = [Scenario().with_overrides({**overrides, 'controller.feedforward': feedforward,
                                          'payload.mass_kg': payload, 'disturbance.seed': s}) for s in range(3)]
        res = simulate_batch(scs)
        assert res.reference_time_stretch > 1.2
        assert np.all(res.tracking_rms_m < 0.02), res.tracking_rms_m
        assert np.all(res.saturated_share < 0.01), res.saturated_share
        if feedforward == 'adaptive':
            assert np.all(res.tracking_rms_m < 0.005), res.tracking_rms_m


def _sim(tmp_path: Path, body: str, *args: str) -> subprocess.CompletedProcess[str]:
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n' + body)
    from conftest import ros_env
    from dds_domains import free_domain

    return subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'sim', '--params', str(path), '--duration', '10',
                           '--json', *args], capture_output=True, text=True, env=ros_env(free_domain()),
                          timeout=300, cwd=ROOT)


def test_sim_json_reports_the_stretch_and_off_warns_with_the_numbers(tmp_path: Path) -> None:
    auto = _sim(tmp_path, '    trajectory:\n      period_s: 30.0\n')
    assert auto.returncode == 0, auto.stderr
    summary = json.loads(auto.stdout)
    assert summary['reference_time_stretch'] == pytest.approx(1.480, abs=0.002)
    assert summary['tracking_rms_m'] < 0.02
    assert 'slowed down 1.480x' in auto.stderr
    off = _sim(tmp_path, '    trajectory:\n      period_s: 30.0\n      time_scaling: off\n')  # YAML: false
    assert off.returncode == 0, off.stderr
    assert json.loads(off.stdout)['reference_time_stretch'] == 1.0
    warning = [line for line in off.stderr.splitlines() if line.startswith('warning:')]
    assert len(warning) == 1, off.stderr
    assert 'v 2.81 m/s against the limit 2 m/s' in warning[0] and '1.480x' in warning[0]
    assert json.loads(off.stdout)['tracking_rms_m'] > 0.1  # as measured: the limiter clips it, nobody follows
    default = _sim(tmp_path, '    trajectory:\n      period_s: 60.0\n')
    assert json.loads(default.stdout)['reference_time_stretch'] == 1.0 and 'warning' not in default.stderr


def test_bad_time_scaling_value_is_one_line_exit_2(tmp_path: Path) -> None:
    out = _sim(tmp_path, '    trajectory:\n      time_scaling: sometimes\n')
    assert out.returncode == 2
    assert out.stderr.strip().count('\n') == 0 and 'trajectory.time_scaling' in out.stderr, out.stderr
