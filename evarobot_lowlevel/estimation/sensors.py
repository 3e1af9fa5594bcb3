"""What the estimator is fed from, and when that is too coarse: for /diagnostics and the run summary."""

from __future__ import annotations

import math

from evarobot_lowlevel.estimation.params import EstimatorParams
from evarobot_lowlevel.model.params import EncoderParams, JointStatesParams

SLOW_EDGES_S = 0.01  # mt: edges further apart than this at 0.1 m/s make the driver speed hold
LOW_RATE_HZ = 50.0  # bench_sensors: at 20 Hz the J_t error reaches 24 % (20 % at 50 Hz and above)


def sensor_report(encoder: EncoderParams, joint_states: JointStatesParams, estimator: EstimatorParams,
                  control_period_s: float, wheel_radius_m: float, *, measured_rate_hz: float = math.nan,
                  measured_jitter_s: float = math.nan, torque_source: str | None = None) -> dict:
    """velocity_method, input_rate_hz, torque_source, stamp_filter_s and warnings (tuple of one-liners)."""
    warnings = []
    cpr = encoder.counts_per_rev
    method = encoder.velocity_method if cpr > 0 else 'ideal'
    if cpr > 0:
        q = 2.0 * math.pi / cpr
        if encoder.velocity_method == 'difference':
            warnings.append(f'driver speed by count difference: steps of {q / control_period_s:.3g} rad/s per '
                            f'{control_period_s:g} s period (encoder.counts_per_rev = {cpr}); the PI chatters and '
                            'the estimates degrade: use encoder.velocity_method mt')
        elif q * wheel_radius_m / 0.1 > SLOW_EDGES_S:
            warnings.append(f'encoder.counts_per_rev = {cpr} is coarse: at 0.1 m/s an edge comes only every '
                            f'{1e3 * q * wheel_radius_m / 0.1:.0f} ms, the driver speed holds in between')
    rate = measured_rate_hz if measured_rate_hz > 0.0 else 1.0 / max(joint_states.period_s, control_period_s)
    if 1.0 / rate > estimator.block_s * 1.5:
        warnings.append(f'joint_states at {rate:.3g} Hz is slower than estimator.robust.block_s = '
                        f'{estimator.block_s:g} s: blocks of {1.0 / rate:.3g} s, change detection slows')
    if rate < LOW_RATE_HZ * 0.95:
        warnings.append(f'joint_states at {rate:.3g} Hz (< {LOW_RATE_HZ:g} Hz): coarse for J_t and d in the turns '
                        '(J_t errors up to about 25 % at 20 Hz)')
    jitter = measured_jitter_s if measured_jitter_s >= 0.0 else joint_states.stamp_jitter_s
    if jitter > 0.1 / rate:
        warnings.append(f'stamps jitter {1e3 * jitter:.3g} ms, over a tenth of the {1e3 / rate:.3g} ms interval: '
                        'the sample times cannot be recovered, intervals are biased')
    elif jitter > 0.0 and estimator.stamp_filter_s <= 0.0:
        warnings.append(f'stamps jitter {1e3 * jitter:.3g} ms with estimator.stamp_filter_s = 0: the payload is '
                        'biased low (about 0.1 kg per ms at 100 Hz)')
    source = torque_source or ('effort' if joint_states.effort else 'voltage')
    return {'velocity_method': method, 'input_rate_hz': rate, 'torque_source': source,
            'stamp_filter_s': estimator.stamp_filter_s, 'warnings': tuple(warnings)}
