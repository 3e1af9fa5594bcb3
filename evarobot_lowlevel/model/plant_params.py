"""The simulated robot apart from the model: `plant.*` parameters that change only the plant.

Every `plant.*` value that mirrors a model parameter defaults to INHERIT (-1): the plant then has the
model's value (`motor.*`, `robot.*`). A per-wheel value (`plant.left.*`, `plant.right.*`) wins over
`plant.motor.*`, which wins over the model. The controller, feedforward, estimator and odometry never
read these: they keep the model's parameters. With every `plant.*` at its default the plant is the
model, bit for bit (model.plant takes the nominal path).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.model.params import MotorParams, RobotParams
from evarobot_lowlevel.parameters import Parameters, param

INHERIT = -1.0
WHEEL = 'plant.motor\'s, then the model\'s'


def inherit(low: float, high: float, doc: str, source: str = "the model's") -> Any:
    """A plant value that defaults to INHERIT (-1 = `source`'s value); otherwise in [low, high]."""
    meta = {'low': INHERIT, 'high': high, 'doc': f'{doc}; -1 = {source}', 'choices': (), 'inherit_low': low}
    return dataclasses.field(default=INHERIT, metadata=meta)


class PlantPart(Parameters):
    """Base of the plant sections: INHERIT or a value in the field's real range."""

    def __post_init__(self) -> None:
        """Ranges, then: an inheriting field is -1 or at least its real lower bound."""
        super().__post_init__()
        for field in dataclasses.fields(self):
            low = field.metadata.get('inherit_low')
            value = getattr(self, field.name)
            if low is not None and value != INHERIT and value < low:
                raise ParameterError(f'{self.qualified(field.name)} = {value!r} is invalid: must be -1 (inherit) '
                                     f'or in [{low}, {field.metadata["high"]}]')


@dataclasses.dataclass(frozen=True)
class PlantMotorParams(PlantPart):
    """Both plant motors (-1 = the model's `motor.*`); a wheel's own `plant.left/right.*` wins."""

    section = 'plant.motor'
    resistance_ohm: float = inherit(1e-4, 1e3, 'R_a of both plant motors (hot motor: higher)')
    inductance_h: float = inherit(1e-7, 1.0, 'L_a of both plant motors')
    torque_constant_nm_per_a: float = inherit(1e-6, 10.0, 'K_t of both plant motors')
    back_emf_constant_v_s_per_rad: float = inherit(1e-6, 10.0, 'K_b of both plant motors')
    rotor_inertia_kg_m2: float = inherit(0.0, 1.0, 'J_m of both plant motors')
    viscous_friction_nm_s_per_rad: float = inherit(0.0, 1.0, 'b_m at the motor shaft of both plant motors')
    coulomb_friction_nm: float = param(0.0, 0.0, 1.0, 'constant friction torque at the motor shaft (the model has '
                                       'none; wheel side: eta times it, smoothed within 0.1 rad/s of standstill)')
    gear_efficiency: float = param(1.0, 0.1, 1.0, 'gearbox efficiency: the wheel gets efficiency x eta x K_t x i '
                                   '(the model: 1)')


@dataclasses.dataclass(frozen=True)
class PlantWheelParams(PlantPart):
    """One plant wheel and its motor (-1 = `plant.motor.*`, then the model's)."""

    wheel_radius_m: float = inherit(0.001, 5.0, 'effective radius of this wheel (worn or compressed tyre)',
                                     "plant.robot's, then the model's")
    resistance_ohm: float = inherit(1e-4, 1e3, 'R_a of this wheel\'s motor', WHEEL)
    inductance_h: float = inherit(1e-7, 1.0, 'L_a of this wheel\'s motor', WHEEL)
    torque_constant_nm_per_a: float = inherit(1e-6, 10.0, 'K_t of this wheel\'s motor', WHEEL)
    back_emf_constant_v_s_per_rad: float = inherit(1e-6, 10.0, 'K_b of this wheel\'s motor', WHEEL)
    rotor_inertia_kg_m2: float = inherit(0.0, 1.0, 'J_m of this wheel\'s motor', WHEEL)
    viscous_friction_nm_s_per_rad: float = inherit(0.0, 1.0, 'b_m at this motor\'s shaft', WHEEL)
    coulomb_friction_nm: float = inherit(0.0, 1.0, 'Coulomb friction at this motor\'s shaft', WHEEL)
    gear_efficiency: float = inherit(0.1, 1.0, 'efficiency of this wheel\'s gearbox', WHEEL)


@dataclasses.dataclass(frozen=True)
class PlantLeftParams(PlantWheelParams):
    """The left plant wheel."""

    section = 'plant.left'


@dataclasses.dataclass(frozen=True)
class PlantRightParams(PlantWheelParams):
    """The right plant wheel."""

    section = 'plant.right'


@dataclasses.dataclass(frozen=True)
class PlantRobotParams(PlantPart):
    """Plant geometry (-1 = the model's `robot.*`)."""

    section = 'plant.robot'
    wheel_separation_m: float = inherit(0.01, 10.0, 'effective wheel separation of the plant')
    wheel_radius_m: float = inherit(0.001, 5.0, 'effective radius of both plant wheels (a wheel\'s own wins)')


@dataclasses.dataclass(frozen=True)
class PlantThermalParams(Parameters):
    """Warming windings: R = R_a (1 + alpha T), dT/dt = (R_th R i^2 - T) / tau, T the rise over ambient."""

    section = 'plant.thermal'
    time_constant_s: float = param(0.0, 0.0, 1e5, 'tau of the winding temperature, 0 = off (R stays R_a)')
    thermal_resistance_k_per_w: float = param(5.0, 0.0, 1e3, 'R_th: steady temperature rise per watt of i^2 R')
    temperature_coefficient_per_k: float = param(0.0039, 0.0, 0.1, 'alpha of the winding (copper: 0.0039)')
    initial_rise_k: float = param(0.0, 0.0, 300.0, 'temperature rise over ambient at the start (R_a is at ambient)')


@dataclasses.dataclass(frozen=True)
class CurrentSensorParams(Parameters):
    """The driver's current measurement that effort is made from: effort = eta K_t (model) x (i + offset + noise)."""

    section = 'plant.current_sensor'
    noise_std_a: float = param(0.0, 0.0, 100.0, 'white noise of each current sample (seeded by disturbance.seed)')
    offset_a: float = param(0.0, -100.0, 100.0, 'constant offset of both current readings')


PLANT_SECTIONS: dict[str, type[Parameters]] = {
    'plant_motor': PlantMotorParams,
    'plant_left': PlantLeftParams,
    'plant_right': PlantRightParams,
    'plant_robot': PlantRobotParams,
    'plant_thermal': PlantThermalParams,
    'current_sensor': CurrentSensorParams,
}


@dataclasses.dataclass(frozen=True)
class WheelTruth:
    """One plant wheel with every value resolved (SI, motor side as in MotorParams)."""

    radius_m: float
    resistance_ohm: float
    inductance_h: float
    torque_constant_nm_per_a: float
    back_emf_constant_v_s_per_rad: float
    rotor_inertia_kg_m2: float
    viscous_friction_nm_s_per_rad: float
    coulomb_friction_nm: float
    gear_efficiency: float
    gear_ratio: float

    @property
    def torque_per_a(self) -> float:
        """Wheel torque per ampere: efficiency x eta x K_t."""
        return self.gear_efficiency * self.gear_ratio * self.torque_constant_nm_per_a

    @property
    def emf_per_rad_s(self) -> float:
        """Back-emf per wheel rad/s: eta x K_b."""
        return self.gear_ratio * self.back_emf_constant_v_s_per_rad

    @property
    def wheel_viscous(self) -> float:
        """Viscous friction at the wheel: eta^2 b_m."""
        return self.gear_ratio**2 * self.viscous_friction_nm_s_per_rad

    @property
    def wheel_coulomb(self) -> float:
        """Coulomb friction at the wheel: eta tau_c."""
        return self.gear_ratio * self.coulomb_friction_nm

    @property
    def wheel_rotor_inertia(self) -> float:
        """Rotor inertia seen at the wheel: eta^2 J_m."""
        return self.gear_ratio**2 * self.rotor_inertia_kg_m2


_WHEEL_MOTOR_FIELDS = ('resistance_ohm', 'inductance_h', 'torque_constant_nm_per_a', 'back_emf_constant_v_s_per_rad',
                       'rotor_inertia_kg_m2', 'viscous_friction_nm_s_per_rad')


@dataclasses.dataclass(frozen=True)
class PlantMismatch:
    """Every `plant.*` section: how the simulated robot differs from the model (defaults: not at all)."""

    motor: PlantMotorParams = PlantMotorParams()
    left: PlantLeftParams = PlantLeftParams()
    right: PlantRightParams = PlantRightParams()
    robot: PlantRobotParams = PlantRobotParams()
    thermal: PlantThermalParams = PlantThermalParams()
    current_sensor: CurrentSensorParams = CurrentSensorParams()

    def dynamics_nominal(self) -> bool:
        """True when the plant's dynamics are the model's (every dynamics section at its defaults)."""
        return (self.motor == PlantMotorParams() and self.left == PlantLeftParams()
                and self.right == PlantRightParams() and self.robot == PlantRobotParams()
                and self.thermal.time_constant_s == 0.0)

    def sensor_nominal(self) -> bool:
        """True when the current sensor is exact."""
        return self.current_sensor == CurrentSensorParams()

    def wheel(self, side: PlantWheelParams, motor: MotorParams, robot: RobotParams,
              radius_multiplier: float = 1.0) -> WheelTruth:
        """One wheel resolved: its own value, else plant.motor's (plant.robot's radius), else the model's
        (the radius: robot.wheel_radius_m x this wheel's `radius_multiplier`)."""
        values: dict[str, float] = {}
        for name in _WHEEL_MOTOR_FIELDS:
            own, shared = getattr(side, name), getattr(self.motor, name)
            values[name] = own if own != INHERIT else shared if shared != INHERIT else getattr(motor, name)
        for name in ('coulomb_friction_nm', 'gear_efficiency'):
            own = getattr(side, name)
            values[name] = own if own != INHERIT else getattr(self.motor, name)
        radius = side.wheel_radius_m if side.wheel_radius_m != INHERIT else self.robot.wheel_radius_m
        values['radius_m'] = radius if radius != INHERIT else robot.wheel_radius_m * radius_multiplier
        return WheelTruth(gear_ratio=motor.gear_ratio, **values)

    def wheels(self, motor: MotorParams, robot: RobotParams) -> tuple[WheelTruth, WheelTruth]:
        """(right, left) plant wheels."""
        return (self.wheel(self.right, motor, robot, robot.right_wheel_radius_multiplier),
                self.wheel(self.left, motor, robot, robot.left_wheel_radius_multiplier))

    def separation_m(self, robot: RobotParams) -> float:
        """The plant's wheel separation."""
        sep = self.robot.wheel_separation_m
        return sep if sep != INHERIT else robot.wheel_separation_m

    def truth(self, motor: MotorParams, robot: RobotParams) -> dict[str, float]:
        """The plant's resolved values as flat names (`plant_truth.left.resistance_ohm`, ...): what a bag records."""
        out: dict[str, float] = {'plant_truth.wheel_separation_m': self.separation_m(robot)}
        for name, wheel in zip(('right', 'left'), self.wheels(motor, robot)):
            for field in dataclasses.fields(WheelTruth):
                out[f'plant_truth.{name}.{field.name}'] = float(getattr(wheel, field.name))
            out[f'plant_truth.{name}.torque_per_a'] = wheel.torque_per_a
        for part in (self.thermal, self.current_sensor):
            out.update({f'plant_truth.{k[len("plant."):]}': float(v) for k, v in part.to_flat().items()})
        return out

    def steady_rise_k(self, current_a: float, resistance_ohm: float) -> float:
        """Steady temperature rise at a constant current: T = R_th R_a i^2 / (1 - alpha R_th R_a i^2)."""
        th = self.thermal
        p = th.thermal_resistance_k_per_w * resistance_ohm * current_a**2
        den = 1.0 - th.temperature_coefficient_per_k * p
        return p / den if den > 0.0 else math.inf
