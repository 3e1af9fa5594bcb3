"""The whole scenario: one parameter set per component, loaded from the same YAML the nodes use."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from evarobot_lowlevel.control.controller import ControllerParams
from evarobot_lowlevel.control.params import LimitParams, PIParams
from evarobot_lowlevel.estimation.model import EstimatorModel
from evarobot_lowlevel.estimation.params import EstimatorParams
from evarobot_lowlevel.model.params import (
    DisturbanceParams,
    EncoderParams,
    JointStatesParams,
    MotorParams,
    PayloadParams,
    RobotParams,
)
from evarobot_lowlevel.model.plant import PlantParams
from evarobot_lowlevel.model.plant_params import (
    PLANT_SECTIONS,
    CurrentSensorParams,
    PlantLeftParams,
    PlantMismatch,
    PlantMotorParams,
    PlantRightParams,
    PlantRobotParams,
    PlantThermalParams,
)
from evarobot_lowlevel.parameters import Parameters, check_known, config_dir, current_names, param, read_yaml
from evarobot_lowlevel.trajectory import TrajectoryParams


@dataclasses.dataclass(frozen=True)
class SimParams(Parameters):
    """Timing of a run."""

    section = 'sim'
    control_period_s: float = param(0.001, 1e-5, 0.1, 'controller and plant period (paper: 1 ms)')
    duration_s: float = param(60.0, 0.001, 3600.0, 'length of the run (paper: 60 s)')


COMPONENTS: dict[str, type[Parameters]] = {
    'motor': MotorParams,
    'robot': RobotParams,
    'payload': PayloadParams,
    'disturbance': DisturbanceParams,
    'encoder': EncoderParams,
    'joint_states': JointStatesParams,
    'controller': PIParams,
    'limits': LimitParams,
    'trajectory': TrajectoryParams,
    'estimator': EstimatorParams,
    'sim': SimParams,
    **PLANT_SECTIONS,  # plant.*: the simulated robot apart from the model (model.plant_params)
}


@dataclasses.dataclass(frozen=True)
class Scenario:
    """Every component's parameters for one run."""

    motor: MotorParams = MotorParams()
    robot: RobotParams = RobotParams()
    payload: PayloadParams = PayloadParams()
    disturbance: DisturbanceParams = DisturbanceParams()
    encoder: EncoderParams = EncoderParams()
    joint_states: JointStatesParams = JointStatesParams()
    controller: PIParams = PIParams()
    limits: LimitParams = LimitParams()
    trajectory: TrajectoryParams = TrajectoryParams()
    estimator: EstimatorParams = EstimatorParams()
    sim: SimParams = SimParams()
    plant_motor: PlantMotorParams = PlantMotorParams()
    plant_left: PlantLeftParams = PlantLeftParams()
    plant_right: PlantRightParams = PlantRightParams()
    plant_robot: PlantRobotParams = PlantRobotParams()
    plant_thermal: PlantThermalParams = PlantThermalParams()
    current_sensor: CurrentSensorParams = CurrentSensorParams()

    @classmethod
    def from_flat(cls, flat: dict[str, Any]) -> Scenario:
        """From dotted names (unknown names are an error; deprecated ones are read as their names now)."""
        flat = current_names(flat, list(COMPONENTS.values()), 'parameters')
        check_known(flat, list(COMPONENTS.values()), 'parameters')
        return cls(**{name: kind.from_flat(flat) for name, kind in COMPONENTS.items()})

    def to_flat(self) -> dict[str, Any]:
        """Dotted names of every parameter."""
        flat: dict[str, Any] = {}
        for name in COMPONENTS:
            flat.update(getattr(self, name).to_flat())
        return flat

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """Copy with some dotted parameters changed (validated)."""
        flat = self.to_flat()
        flat.update(current_names(overrides, list(COMPONENTS.values()), 'parameters'))
        return Scenario.from_flat(flat)

    def mismatch(self) -> PlantMismatch:
        """The `plant.*` sections: how the simulated robot differs from the model."""
        return PlantMismatch(self.plant_motor, self.plant_left, self.plant_right, self.plant_robot, self.plant_thermal,
                             self.current_sensor)

    def plant(self) -> PlantParams:
        """Plant parameter bundle: the model's motor and robot, and the `plant.*` sections over them."""
        return PlantParams(self.motor, self.robot, self.payload, self.disturbance, self.encoder,
                           self.sim.control_period_s, self.mismatch())

    def plant_truth(self) -> dict[str, float]:
        """The simulated robot's resolved values (`plant_truth.*`): what a bag records for an analysis."""
        return self.mismatch().truth(self.motor, self.robot)

    def controller_params(self) -> ControllerParams:
        """Controller parameter bundle."""
        return ControllerParams(self.controller, self.limits, self.robot, self.motor, self.sim.control_period_s)

    def joint_states_period_s(self) -> float:
        """Nominal joint_states period: 1 / joint_states.rate_hz, at least one control period."""
        return max(self.joint_states.period_s, self.sim.control_period_s)

    def estimator_model(self) -> EstimatorModel:
        """What the estimator knows of the robot; its input comes at joint_states.rate_hz."""
        return EstimatorModel.build(self.motor, self.robot, self.joint_states_period_s())


def default_params_file() -> Path:
    """The shipped `config/evarobot.yaml`."""
    return config_dir() / 'evarobot.yaml'


def load_scenario(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Scenario:
    """Scenario from a ROS-style YAML file (defaults if None) plus dotted overrides."""
    flat: dict[str, Any] = {}
    if path is not None:
        flat = current_names(read_yaml(path), list(COMPONENTS.values()), str(path))
        check_known(flat, list(COMPONENTS.values()), str(path))
    flat.update(current_names(overrides or {}, list(COMPONENTS.values()), 'parameters'))
    return Scenario.from_flat(flat)
