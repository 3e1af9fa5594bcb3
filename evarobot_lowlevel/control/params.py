"""Parameter sets of the controller and its command limits."""

from __future__ import annotations

import dataclasses

from evarobot_lowlevel.parameters import Parameters, param


@dataclasses.dataclass(frozen=True)
class PIParams(Parameters):
    """Per-wheel PI on wheel speed, eq. (27), gains of eq. (28)."""

    section = 'controller'
    kp_right_v_s_per_rad: float = param(14.70, 0.0, 1e4, 'K_P right, eq. (28a)')
    ki_right_v_per_rad: float = param(70.25, 0.0, 1e6, 'K_I right, eq. (28a)')
    kp_left_v_s_per_rad: float = param(14.70, 0.0, 1e4, 'K_P left, eq. (28b)')
    ki_left_v_per_rad: float = param(70.25, 0.0, 1e6, 'K_I left, eq. (28b)')
    anti_windup: str = param('back_calculation', doc='integrator protection at the supply limit',
                             choices=('back_calculation', 'conditional'))
    tracking_time_s: float = param(0.0, 0.0, 100.0, 'back-calculation time constant, 0 = K_P/K_I')
    feedforward: str = param('none', doc='model feedforward added to the PI: none = PI alone, nominal = robot '
                             'without payload, adaptive = estimated m, J_t, d', choices=('none', 'nominal', 'adaptive'))
    feedforward_payload_std_kg: float = param(10.0, 1e-6, 1e4, 'adaptive: spread of the payload around 0 kg '
                                              'that an estimate is weighed against')
    feedforward_inertia_std_kg_m2: float = param(0.3, 1e-9, 1e4, 'adaptive: spread of J_t around the nominal')
    feedforward_d_std_m: float = param(0.1, 1e-9, 10.0, 'adaptive: spread of d around the nominal')
    feedforward_max_payload_kg: float = param(20.0, 0.0, 1e4, 'adaptive: largest payload used')
    feedforward_max_inertia_kg_m2: float = param(2.0, 0.0, 1e4, 'adaptive: largest J_t used')
    feedforward_max_d_m: float = param(0.2, 0.0, 10.0, 'adaptive: largest |d| used')
    feedforward_payload_rate_kg_per_s: float = param(5.0, 0.0, 1e4, 'adaptive: fastest change of the payload used')
    feedforward_inertia_rate_kg_m2_per_s: float = param(0.3, 0.0, 1e4, 'adaptive: fastest change of J_t used')
    feedforward_d_rate_m_per_s: float = param(0.2, 0.0, 100.0, 'adaptive: fastest change of d used')
    feedforward_spread_time_s: float = param(10.0, 0.0, 1e4, 'adaptive: window over which an estimate\'s own '
                                             'wandering is measured and distrusted, 0 = off')
    feedforward_min_excitation: float = param(0.001, 0.0, 1e6, 'adaptive: nominal model while the robust '
                                              'estimator\'s excitation figure (the data\'s weight over the '
                                              'prior\'s, least direction) is below this')
    feedforward_min_excitation_paper: float = param(1.0, 0.0, 1e6, 'adaptive: nominal model while the paper '
                                                    'estimator\'s excitation figure (rho_0 over the mean '
                                                    'diagonal of P) is below this')
    feedforward_change_hold_s: float = param(0.5, 0.0, 1e4, 'adaptive: nominal model for this long after a '
                                             'detected payload change')
    feedforward_doubt_gain: float = param(0.5, 0.0, 1.0, 'adaptive: share of the (nominal) feedforward kept while '
                                          'the model is in doubt (no standard deviation yet, low excitation, change '
                                          'in progress); 0 = PI alone')
    feedforward_gain_rate_per_s: float = param(0.1, 1e-3, 1e6, 'adaptive: fastest change of that share (1/s)')


@dataclasses.dataclass(frozen=True)
class LimitParams(Parameters):
    """Limits on the commanded v and w and their rates, as diff_drive_controller has them."""

    section = 'limits'
    linear_has_velocity_limits: bool = param(True, doc='clamp v')
    linear_max_velocity_mps: float = param(2.0, -100.0, 100.0, 'v upper limit')
    linear_min_velocity_mps: float = param(-2.0, -100.0, 100.0, 'v lower limit')
    linear_has_acceleration_limits: bool = param(True, doc='rate-limit v')
    linear_max_acceleration_mps2: float = param(2.0, 0.0, 1e3, 'dv/dt upper limit')
    linear_min_acceleration_mps2: float = param(-2.0, -1e3, 0.0, 'dv/dt lower limit (deceleration)')
    angular_has_velocity_limits: bool = param(True, doc='clamp w')
    angular_max_velocity_radps: float = param(3.0, -100.0, 100.0, 'w upper limit')
    angular_min_velocity_radps: float = param(-3.0, -100.0, 100.0, 'w lower limit')
    angular_has_acceleration_limits: bool = param(True, doc='rate-limit w')
    angular_max_acceleration_radps2: float = param(6.0, 0.0, 1e3, 'dw/dt upper limit')
    angular_min_acceleration_radps2: float = param(-6.0, -1e3, 0.0, 'dw/dt lower limit')

    def __post_init__(self) -> None:
        """Also check the limits for meaning: min <= 0 < max (the robot can stand still and go forward) for
        each velocity limit in use, and a rate limit in use lets the speed both rise and fall."""
        super().__post_init__()
        from evarobot_lowlevel.errors import ParameterError

        for axis, unit in (('linear', 'mps'), ('angular', 'radps')):
            low = getattr(self, f'{axis}_min_velocity_{unit}')
            high = getattr(self, f'{axis}_max_velocity_{unit}')
            name_low, name_high = f'limits.{axis}_min_velocity_{unit}', f'limits.{axis}_max_velocity_{unit}'
            if low > high:
                raise ParameterError(f'{name_low} = {low} is invalid: must be <= {name_high} ({high})')
            if getattr(self, f'{axis}_has_acceleration_limits'):
                for bound, sign, change in (('max', '>', 'rise'), ('min', '<', 'fall')):
                    name = f'{axis}_{bound}_acceleration_{unit}2'
                    if getattr(self, name) == 0.0:
                        raise ParameterError(f'limits.{name} = 0.0 is invalid: must be {sign} 0 while '
                                             f'{axis}_has_acceleration_limits (else the speed could never {change})')
            if not getattr(self, f'{axis}_has_velocity_limits'):
                continue
            if high <= 0.0:
                raise ParameterError(f'{name_high} = {high} is invalid: a maximum speed must be > 0 (else the '
                                     'robot cannot move forward)')
            if low > 0.0:
                raise ParameterError(f'{name_low} = {low} is invalid: must be <= 0 (else the robot cannot stop: '
                                     'a braking command would be raised to it)')
