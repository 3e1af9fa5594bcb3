"""Controller: R_r^w, PI with anti-windup, limits, bad input, and the reference trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evarobot_lowlevel.control.controller import ControllerParams, WheelController
from evarobot_lowlevel.control.kinematics import body_matrix, wheel_matrix
from evarobot_lowlevel.control.params import LimitParams, PIParams
from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.model.kernels import MEAS_VEL_L, MEAS_VEL_R
from evarobot_lowlevel.model.params import DisturbanceParams
from evarobot_lowlevel.model.plant import Plant, PlantParams, initial_state
from evarobot_lowlevel.trajectory import Trajectory, TrajectoryParams


def test_wheel_matrix_is_eq7_and_inverts() -> None:
    rw = wheel_matrix(0.086, 0.3175)
    assert rw @ np.array([1.0, 0.0]) == pytest.approx([1 / 0.086, 1 / 0.086])
    assert rw @ np.array([0.0, 1.0]) == pytest.approx([0.3175 / (2 * 0.086), -0.3175 / (2 * 0.086)])
    assert body_matrix(0.086, 0.3175) @ rw == pytest.approx(np.eye(2))


def _step_overshoot(pi: PIParams) -> tuple[float, float]:
    """Closed loop on the plant: 0 -> 2 m/s step that saturates the supply; (overshoot m/s, peak V)."""
    plant_params = PlantParams(disturbance=DisturbanceParams(std_nm=0.0))
    plant = Plant(plant_params, initial_state(plant_params, 0, 0, 0, 0, 0))
    limits = LimitParams(linear_has_acceleration_limits=False, linear_max_velocity_mps=3.0)
    ctrl = WheelController(ControllerParams(pi=pi, limits=limits))
    speeds, peak = [], 0.0
    for _ in range(4000):
        e_r, e_l, _, _ = ctrl.step(2.0, 0.0, plant.meas[MEAS_VEL_R], plant.meas[MEAS_VEL_L])
        applied = plant.step(e_l, e_r)
        peak = max(peak, abs(applied[0]))
        speeds.append(plant.state[3])
    return max(speeds) - 2.0, peak


@pytest.mark.parametrize('mode', ['back_calculation', 'conditional'])
def test_anti_windup_limits_overshoot_after_saturation(mode: str) -> None:
    overshoot, peak = _step_overshoot(PIParams(anti_windup=mode))
    wound_up, _ = _step_overshoot(PIParams(anti_windup='back_calculation', tracking_time_s=100.0))
    assert peak == 12.0  # the step does saturate
    assert overshoot < 0.02
    assert wound_up > 5 * max(overshoot, 0.01)  # barely protected integrator overshoots much more


def test_pi_is_eq27() -> None:
    ctrl = WheelController(ControllerParams(limits=LimitParams(linear_has_acceleration_limits=False)))
    e_r, e_l, ref_r, ref_l = ctrl.step(0.086, 0.0, 0.5, 0.25)  # ref wheel speed 1 rad/s
    assert (ref_r, ref_l) == pytest.approx((1.0, 1.0))
    assert e_r == pytest.approx(14.70 * 0.5)
    assert e_l == pytest.approx(14.70 * 0.75)
    e_r2, _, _, _ = ctrl.step(0.086, 0.0, 0.5, 0.25)
    assert e_r2 == pytest.approx(14.70 * 0.5 + 70.25 * 0.5 * 1e-3)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_nonfinite_command_or_measurement_gives_zero_volts(bad: float) -> None:
    ctrl = WheelController(ControllerParams())
    assert ctrl.step(bad, 0.0, 1.0, 1.0)[:2] == (0.0, 0.0)
    assert ctrl.step(0.0, bad, 1.0, 1.0)[:2] == (0.0, 0.0)
    assert ctrl.step(1.0, 0.0, bad, 1.0)[:2] == (0.0, 0.0)
    assert np.all(np.isfinite(ctrl.state))


def test_limits_clamp_velocity_and_rate() -> None:
    limits = LimitParams(linear_max_velocity_mps=1.0, linear_max_acceleration_mps2=0.5)
    ctrl = WheelController(ControllerParams(limits=limits))
    refs = [ctrl.step(5.0, 0.0, 0.0, 0.0)[2] * 0.086 for _ in range(3000)]
    assert np.diff(refs).max() <= 0.5e-3 + 1e-12
    assert max(refs) == pytest.approx(1.0)
    with pytest.raises(ParameterError, match='limits.linear_min_velocity_mps'):
        LimitParams(linear_min_velocity_mps=2.0, linear_max_velocity_mps=1.0)


def test_eight_matches_the_paper_initial_state_and_derivatives() -> None:
    traj = Trajectory(TrajectoryParams())
    x, y, yaw, v, w = traj.initial()
    assert (x, y) == (1.0, 1.0)
    assert math.degrees(yaw) == pytest.approx(63.43, abs=0.01)
    assert v == pytest.approx(1.405, abs=1e-3)
    assert w == pytest.approx(0.0, abs=1e-12)
    h = 1e-5
    for t in np.linspace(0.0, 60.0, 37):
        x0, y0, yaw0, v0, w0 = traj.at(t)
        x1, y1, yaw1, _, _ = traj.at(t + h)
        assert math.hypot(x1 - x0, y1 - y0) / h == pytest.approx(v0, rel=1e-4)
        dyaw = math.remainder(yaw1 - yaw0, 2 * math.pi)
        assert dyaw / h == pytest.approx(w0, abs=1e-4)
        assert abs(w0) < 0.62


@pytest.mark.parametrize('kind', ['circle', 'line'])
def test_circle_and_line_are_consistent(kind: str) -> None:
    traj = Trajectory(TrajectoryParams(kind=kind, speed_mps=0.8, radius_m=2.0, heading_rad=0.3))
    h = 1e-5
    for t in (0.0, 3.0, 7.5):
        x0, y0, yaw0, v0, w0 = traj.at(t)
        x1, y1, _, _, _ = traj.at(t + h)
        assert (x1 - x0) / h == pytest.approx(v0 * math.cos(yaw0), abs=1e-4)
        assert (y1 - y0) / h == pytest.approx(v0 * math.sin(yaw0), abs=1e-4)
    assert traj.at(0.0)[:3] == pytest.approx((1.0, 1.0, 0.3))
