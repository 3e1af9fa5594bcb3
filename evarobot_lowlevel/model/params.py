"""Parameter sets of the plant (Table I, Table II, docs/model.md defaults)."""

from __future__ import annotations

import dataclasses
import math

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.parameters import Parameters, param


@dataclasses.dataclass(frozen=True)
class MotorParams(Parameters):
    """One wheel's DC motor, gearbox and driver (Table I; gear ratio and supply from docs/model.md)."""

    section = 'motor'
    torque_constant_nm_per_a: float = param(0.018349, 1e-6, 10.0, 'K_t, Table I')
    back_emf_constant_v_s_per_rad: float = param(0.018344, 1e-6, 10.0, 'K_b = 1.921 mV/rpm, Table I')
    rotor_inertia_kg_m2: float = param(1.218271e-5, 0.0, 1.0, 'J_m, Table I')
    viscous_friction_nm_s_per_rad: float = param(1e-4, 0.0, 1.0, 'b_m, Table I')
    resistance_ohm: float = param(0.621532, 1e-4, 1e3, 'R_a, Table I')
    inductance_h: float = param(0.72e-3, 1e-7, 1.0, 'L_a, Table I')
    gear_ratio: float = param(14.0, 1.0, 1000.0, 'eta, motor turns per wheel turn')
    supply_voltage_v: float = param(12.0, 0.1, 100.0, 'armature voltage is clamped to +-supply')
    current_limit_a: float = param(0.0, 0.0, 1000.0, 'driver current limit, 0 = none')


@dataclasses.dataclass(frozen=True)
class RobotParams(Parameters):
    """Robot body without payload (Table II); body frame at the axle centre P, x forward."""

    section = 'robot'
    wheel_separation_m: float = param(0.3175, 0.01, 10.0, 'L')
    wheel_radius_m: float = param(0.086, 0.001, 5.0, 'r')
    left_wheel_radius_multiplier: float = param(1.0, 0.5, 1.5, 'k_l: the left wheel\'s radius is r k_l '
                                                '(diff_drive_controller\'s name)')
    right_wheel_radius_multiplier: float = param(1.0, 0.5, 1.5, 'k_r: the right wheel\'s radius is r k_r')
    mass_kg: float = param(13.402, 0.1, 1e4, 'm_r')
    inertia_kg_m2: float = param(0.29172, 1e-6, 1e4, 'J_r about the robot CoM')
    com_x_m: float = param(0.0, -1.0, 1.0, 'robot CoM x in the body frame')


@dataclasses.dataclass(frozen=True)
class PayloadParams(Parameters):
    """Payload carried by the robot; can change at run time."""

    section = 'payload'
    mass_kg: float = param(0.0, 0.0, 50.0, 'm_pl')
    com_x_m: float = param(-0.05, -1.0, 1.0, 'payload CoM x in the body frame (negative = behind P)')
    inertia_kg_m2: float = param(0.0, 0.0, 100.0, 'payload inertia about its own CoM (0 = point mass)')
    changes: str = param('', doc='schedule "T:KG,T:KG,...": at plant time T s the payload becomes KG kg')

    def __post_init__(self) -> None:
        """Check the ranges, and that `changes` parses."""
        super().__post_init__()
        payload_changes(self.changes)


def payload_changes(text: str) -> tuple[tuple[float, float], ...]:
    """Parse a payload schedule "T:KG,..." into (time_s, mass_kg) pairs sorted by time.

    Raises ParameterError naming `payload.changes` for anything else than T >= 0 s and KG in [0, 50].
    """
    out = []
    for item in (part.strip() for part in text.split(',')):
        if not item:
            continue
        try:
            t_text, kg_text = item.split(':')
            t_s, kg = float(t_text), float(kg_text)
        except ValueError:
            t_s = kg = math.nan
        if not (math.isfinite(t_s) and math.isfinite(kg) and t_s >= 0.0 and 0.0 <= kg <= 50.0):
            raise ParameterError(f'payload.changes = {text!r} is invalid: must be T:KG[,T:KG...] with T >= 0 s '
                                 f'and KG in [0, 50] ({item!r})')
        out.append((t_s, kg))
    return tuple(sorted(out))


@dataclasses.dataclass(frozen=True)
class DisturbanceParams(Parameters):
    """Disturbance torque at each wheel: band-limited white noise, Simulink semantics."""

    section = 'disturbance'
    std_nm: float = param(0.05, 0.0, 100.0, 'standard deviation of each held sample, 0 = off')
    noise_power_nm2_s: float = param(0.0, 0.0, 1e4, 'Simulink noise power; > 0 overrides std_nm')
    sample_time_s: float = param(0.01, 1e-4, 100.0, 'each sample is held this long')
    seed: int = param(0, 0, 2**32 - 1, 'random seed; the wheels get independent streams')

    @property
    def effective_std_nm(self) -> float:
        """Sample standard deviation: variance = noise_power / sample_time when power is given."""
        if self.noise_power_nm2_s > 0.0:
            return math.sqrt(self.noise_power_nm2_s / self.sample_time_s)
        return self.std_nm


VELOCITY_METHODS = ('mt', 'difference')


@dataclasses.dataclass(frozen=True)
class EncoderParams(Parameters):
    """Wheel encoders and the driver's speed estimate from their counts.

    The encoder sits on the motor shaft: it counts quadrature edges (4 per line) of the motor, and
    the gear turns them into counts_per_rev = lines * 4 * eta per wheel turn (44 CPR, gear 14: 2464).
    """

    section = 'encoder'
    counts_per_rev: int = param(0, 0, 10_000_000, 'counts per wheel revolution (motor edges x gear), 0 = ideal')
    quadrature: bool = param(True, doc='counts are quadrature edges: counts_per_rev must be a multiple of 4')
    velocity_method: str = param('mt', doc='driver speed from counts: mt = edge timing (M/T), '
                                 'difference = count difference over one control period', choices=VELOCITY_METHODS)
    edge_timer_resolution_s: float = param(1e-6, 0.0, 1e-3, 'mt: resolution of the edge capture timer, 0 = exact')

    def __post_init__(self) -> None:
        """Ranges, then the quadrature rule."""
        super().__post_init__()
        if self.quadrature and self.counts_per_rev % 4:
            raise ParameterError(f'encoder.counts_per_rev = {self.counts_per_rev} is invalid: must be a multiple '
                                 'of 4 with encoder.quadrature true (4 edges per line)')


@dataclasses.dataclass(frozen=True)
class JointStatesParams(Parameters):
    """joint_states as the motor driver publishes them (the PI stays on the driver at the control period)."""

    section = 'joint_states'
    rate_hz: float = param(1000.0, 20.0, 1000.0, 'publish rate; the estimator is fed at this rate')
    stamp_jitter_s: float = param(0.0, 0.0, 0.05, 'std of the stamps around the sample times (Gaussian, seeded '
                                  'by disturbance.seed)')
    effort: bool = param(True, doc='true: effort = the model\'s eta K_t x the measured current (plant.current_sensor); '
                         'false: left empty '
                         '(the estimator forms the torque from wheel_voltage and the motor model)')

    @property
    def period_s(self) -> float:
        """Nominal time between two samples."""
        return 1.0 / self.rate_hz


@dataclasses.dataclass(frozen=True)
class MassProperties:
    """Mass, CoM and inertia of robot + payload, as the body dynamics use them."""

    mass_kg: float
    com_x_m: float
    inertia_p_kg_m2: float

    @property
    def d_m(self) -> float:
        """Paper's d: distance of G behind P (eq. 5a), d = -x_G."""
        return -self.com_x_m


def mass_properties(robot: RobotParams, payload: PayloadParams) -> MassProperties:
    """m, x_G and J_t about P from robot and payload (docs/model.md, 'Which inertia')."""
    m = robot.mass_kg + payload.mass_kg
    x_g = (robot.mass_kg * robot.com_x_m + payload.mass_kg * payload.com_x_m) / m
    j_t = (
        robot.inertia_kg_m2
        + robot.mass_kg * robot.com_x_m**2
        + payload.inertia_kg_m2
        + payload.mass_kg * payload.com_x_m**2
    )
    return MassProperties(mass_kg=m, com_x_m=x_g, inertia_p_kg_m2=j_t)


def reflected_rotor(motor: MotorParams, robot: RobotParams) -> tuple[float, float]:
    """Rotor inertia seen by the body: extra mass (kg) and extra inertia about P (kg m^2)."""
    j_w = motor.gear_ratio**2 * motor.rotor_inertia_kg_m2
    r, sep = robot.wheel_radius_m, robot.wheel_separation_m
    return 2.0 * j_w / r**2, j_w * sep**2 / (2.0 * r**2)
