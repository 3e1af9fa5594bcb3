"""Compiled kernels loaded before a node's first step: each node warms the core calls of its loop.

A node calls its core once in its constructor (plant step and odometry, wheel PI step, estimator update)
so that step 0 does not wait for numba. From an empty cache (a first start after an install) that
compiles for a minute or more. `evarobot run` therefore calls `warm_kernels` before any node exists:
node processes that compile would miss its start-up wait, and the plant's first steps its command
timeout. No ROS here: the same calls serve any node and the command line.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from evarobot_lowlevel.first_run import cache_is_cold
from evarobot_lowlevel.sim.params import Scenario

__all__ = ['cache_is_cold', 'warm_kernels']

if TYPE_CHECKING:
    from evarobot_lowlevel.control.controller import ControllerParams
    from evarobot_lowlevel.model.plant import PlantParams


def warm_plant(params: PlantParams, state: np.ndarray) -> None:
    """The plant node's loop: a step from a copy of `state`, and the odometry update."""
    from evarobot_lowlevel.model.odometry import odometry_state, odometry_update
    from evarobot_lowlevel.model.plant import Plant

    Plant(params, state).step(0.0, 0.0)
    robot = params.robot
    odometry_update(odometry_state(0.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0, robot.wheel_radius_m, robot.wheel_separation_m,
                    robot.left_wheel_radius_multiplier, robot.right_wheel_radius_multiplier)


def warm_controller(params: ControllerParams, state: np.ndarray | None) -> None:
    """The controller node's loop: a wheel PI step from a copy of `state`."""
    from evarobot_lowlevel.control.controller import WheelController

    WheelController(params, state).step(0.0, 0.0, 0.0, 0.0)


def warm_estimator(scenario: Scenario) -> None:
    """The estimator node's loop: an update of a fresh estimator, and its estimate."""
    from evarobot_lowlevel.estimation.estimator import Estimator

    estimator = Estimator(scenario.estimator, scenario.estimator_model())
    estimator.update(1.0, 1.0, 0.1, 0.1, 1.0, 0.0)
    estimator.estimate()


def start_reference(scenario: Scenario) -> tuple[float, float, float, float, float]:
    """(x m, y m, yaw rad, v m/s, w rad/s) of the reference at t = 0: where the plant starts, and the speeds
    a bumpless PI starts at."""
    from evarobot_lowlevel.trajectory.scaling import scaled_trajectory

    return scaled_trajectory(scenario)[0].at(0.0)


def plant_start_state(scenario: Scenario, reference: tuple[float, float, float, float, float]) -> np.ndarray:
    """The plant's state on the `start_reference`, at the PI's equilibrium."""
    from evarobot_lowlevel.model.plant import initial_state

    return initial_state(scenario.plant(), *reference)


def controller_start_state(scenario: Scenario, reference: tuple[float, float, float, float, float]) -> np.ndarray:
    """The bumpless PI's state: integrators at the steady-state voltages of the `start_reference` speeds."""
    from evarobot_lowlevel.control.controller import initial_controller_state
    from evarobot_lowlevel.model.dynamics import steady_state_voltages

    v0, w0 = reference[3], reference[4]
    return initial_controller_state(scenario.controller_params(), v0, w0,
                                    steady_state_voltages(v0, w0, scenario.plant().body()))


def warm_kernels(scenario: Scenario) -> float:
    """What the plant, controller and estimator nodes warm at their start, here; the seconds it took."""
    start = time.perf_counter()
    reference = start_reference(scenario)
    warm_plant(scenario.plant(), plant_start_state(scenario, reference))
    warm_controller(scenario.controller_params(), controller_start_state(scenario, reference))
    warm_estimator(scenario)
    return time.perf_counter() - start
