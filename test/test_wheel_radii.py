"""Per-wheel radii in the model (`robot.left_wheel_radius_multiplier`, `robot.right_wheel_radius_multiplier`):
the controller's wheel references, the odometry, the estimator's and the plant's inheritance use each
wheel's radius; a model that knows the plant's unequal wheels drives the reference, one that does not
bends off it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evarobot_lowlevel.control import kernels as ck
from evarobot_lowlevel.control.controller import controller_constants
from evarobot_lowlevel.estimation import stream as st
from evarobot_lowlevel.estimation.estimator import Estimator
from evarobot_lowlevel.model.odometry import OD_X, OD_Y, OD_YAW, odometry_state, odometry_update
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

K_L, K_R = 1.02, 0.99  # the left wheel 2 % larger than wheel_radius_m, the right 1 % smaller
UNEQUAL = {'robot.left_wheel_radius_multiplier': K_L, 'robot.right_wheel_radius_multiplier': K_R}
R = Scenario().robot.wheel_radius_m
PLANT = {'plant.left.wheel_radius_m': K_L * R, 'plant.right.wheel_radius_m': K_R * R}


@pytest.mark.timeout(120)
def test_wheel_references_and_odometry_use_each_wheels_radius() -> None:
    sc = Scenario().with_overrides(UNEQUAL)
    r, sep = sc.robot.wheel_radius_m, sc.robot.wheel_separation_m
    v, w = 0.4, 0.3
    w_r, w_l = ck.wheel_references(v, w, controller_constants(sc.controller_params()))
    # each wheel's rim speed is its radius times its speed: together they give back (v, w), eq. (7)
    rim_r, rim_l = r * K_R * w_r, r * K_L * w_l
    assert 0.5 * (rim_r + rim_l) == pytest.approx(v, rel=1e-12)
    assert (rim_r - rim_l) / sep == pytest.approx(w, rel=1e-12)
    # a straight metre: the larger left wheel turns less; the per-wheel odometry stays on the x axis
    od = odometry_state(0.0, 0.0, 0.0, 0.0, 0.0)
    odometry_update(od, 1.0 / (r * K_L), 1.0 / (r * K_R), r, sep, K_L, K_R)
    assert (od[OD_X], od[OD_Y], od[OD_YAW]) == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)
    one_radius = odometry_state(0.0, 0.0, 0.0, 0.0, 0.0)
    odometry_update(one_radius, 1.0 / (r * K_L), 1.0 / (r * K_R), r, sep, 1.0, 1.0)
    assert abs(one_radius[OD_YAW]) > 0.05  # the same wheel angles read as a turn with one radius


@pytest.mark.timeout(60)
def test_estimator_and_plant_take_the_models_wheels() -> None:
    sc = Scenario().with_overrides(UNEQUAL)
    est = Estimator(sc.estimator, sc.estimator_model())
    assert (est.constants[st.SK_K_L], est.constants[st.SK_K_R]) == (K_L, K_R)
    right, left = sc.plant().wheels()  # no plant.* set: the plant is the model, each wheel its own radius
    assert (left.radius_m, right.radius_m) == (R * K_L, R * K_R)
    assert not sc.plant().nominal and Scenario().plant().nominal
    with pytest.raises(Exception, match='multiplier'):
        Scenario().with_overrides({'robot.left_wheel_radius_multiplier': 2.0})


def _tracking_rms_m(sc: Scenario) -> float:
    log = simulate(sc)
    err = log.true_state[:, :2] - log.ref_pose[:, :2]
    return float(math.sqrt(np.mean(np.sum(err**2, axis=1))))


@pytest.mark.timeout(600)
def test_model_with_the_plants_wheels_tracks_like_the_nominal_robot() -> None:
    base = Scenario().with_overrides({'sim.duration_s': 20.0, 'disturbance.seed': 3})
    nominal = _tracking_rms_m(base)
    knows = _tracking_rms_m(base.with_overrides({**PLANT, **UNEQUAL}))
    one_radius = _tracking_rms_m(base.with_overrides(PLANT))
    assert knows <= 1.2 * nominal, (knows, nominal)
    assert one_radius > 10.0 * nominal, (one_radius, nominal)
