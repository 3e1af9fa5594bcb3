"""A calibration as a `--params` file (model values the loader accepts, the rest as comments) and as text."""

from __future__ import annotations

import math

from evarobot_lowlevel.calibration.fit import Calibration
from evarobot_lowlevel.calibration.gains import calibrated_gains

HEADER = '# evarobot calibrate'  # how a params file of this command starts (--overwrite replaces only those)
GAINS_HOW = "the model's gain re-derived for this wheel: the model's wheel-loop poles (docs/calibration.md)"


def _mean_std(a: float, sa: float, b: float, sb: float) -> tuple[float, float]:
    """Mean of two independent values and its standard deviation."""
    return 0.5 * (a + b), 0.5 * math.hypot(sa, sb)


def radius_multipliers(left_m: float, left_std_m: float, right_m: float,
                       right_std_m: float) -> tuple[float, float, float, float]:
    """(k_l, std, k_r, std): each radius over the mean of the two, std by the delta method (independent radii)."""
    mean = 0.5 * (left_m + right_m)
    # d(l / mean) / dl = r / (2 mean^2), d(l / mean) / dr = -l / (2 mean^2); the right one alike
    std = math.hypot(right_m * left_std_m, left_m * right_std_m) / (2.0 * mean * mean)
    return left_m / mean, std, right_m / mean, std


def model_values(cal: Calibration) -> dict[str, tuple[float, float, str]]:
    """Dotted model parameter -> (value, std, how it was formed) from the fits."""
    eta = cal.gear_ratio
    out: dict[str, tuple[float, float, str]] = {}
    if cal.armature:
        left, right = cal.armature
        for name, attr, scale in (('motor.resistance_ohm', 'resistance_ohm', 1.0),
                                  ('motor.back_emf_constant_v_s_per_rad', 'emf_v_s_per_rad', 1.0 / eta),
                                  ('motor.inductance_h', 'inductance_h', 1.0)):
            m, s = _mean_std(getattr(left.value, attr), getattr(left.std, attr), getattr(right.value, attr),
                             getattr(right.std, attr))
            out[name] = (m * scale, s * scale, 'mean of the wheels' + (' / eta' if scale != 1.0 else ''))
    if cal.torque and not cal.torque[0].per_volt:
        left, right = cal.torque
        m, s = _mean_std(left.value.scale, left.std.scale, right.value.scale, right.std.scale)
        out['motor.torque_constant_nm_per_a'] = (m / eta, s / eta, 'torque scale / eta, mean of the wheels')
        m, s = _mean_std(left.value.viscous_nm_s_per_rad, left.std.viscous_nm_s_per_rad,
                         right.value.viscous_nm_s_per_rad, right.std.viscous_nm_s_per_rad)
        out['motor.viscous_friction_nm_s_per_rad'] = (max(m, 0.0) / eta**2, s / eta**2,
                                                      'wheel viscous / eta^2, mean of the wheels')
    if cal.geometry:
        g, s = cal.geometry.value, cal.geometry.std
        m, sm = _mean_std(g.radius_left_m, s.radius_left_m, g.radius_right_m, s.radius_right_m)
        out['robot.wheel_radius_m'] = (m, sm, 'mean of the wheels')
        k_l, sk_l, k_r, sk_r = radius_multipliers(g.radius_left_m, s.radius_left_m, g.radius_right_m, s.radius_right_m)
        out['robot.left_wheel_radius_multiplier'] = (k_l, sk_l, 'left radius / the mean')
        out['robot.right_wheel_radius_multiplier'] = (k_r, sk_r, 'right radius / the mean')
        out['robot.wheel_separation_m'] = (g.separation_m, s.separation_m, 'fitted')
    return out


def per_wheel(cal: Calibration) -> list[tuple[str, str, float, float, float, float, float]]:
    """(name, unit, model, left, left std, right, right std) of every per-wheel fitted value."""
    model = cal.model
    eta = cal.gear_ratio
    rows = []
    if cal.armature:
        left, right = cal.armature
        motor = model.motor
        for name, unit, attr, m in (('resistance_ohm', 'ohm', 'resistance_ohm', motor.resistance_ohm),
                                    ('emf_per_wheel_rad_s (eta K_b)', 'V s/rad', 'emf_v_s_per_rad',
                                     eta * motor.back_emf_constant_v_s_per_rad),
                                    ('inductance_h', 'H', 'inductance_h', motor.inductance_h)):
            rows.append((name, unit, m, getattr(left.value, attr), getattr(left.std, attr), getattr(right.value, attr),
                         getattr(right.std, attr)))
    if cal.torque:
        left, right = cal.torque
        motor = model.motor
        s_model = eta * motor.torque_constant_nm_per_a
        b_model = eta**2 * motor.viscous_friction_nm_s_per_rad
        if left.per_volt:
            names = (('torque_per_volt (s / R_a)', 'N m/V', 'scale', s_model / motor.resistance_ohm),
                     ('total_damping (s eta K_b / R_a + b)', 'N m s/rad', 'viscous_nm_s_per_rad',
                      s_model * eta * motor.back_emf_constant_v_s_per_rad / motor.resistance_ohm + b_model))
        else:
            names = (('torque_scale (eta K_t)', 'N m/A', 'scale', s_model),
                     ('wheel_viscous (eta^2 b_m)', 'N m s/rad', 'viscous_nm_s_per_rad', b_model))
        for name, unit, attr, m in (*names, ('wheel_coulomb (eta tau_c)', 'N m', 'coulomb_nm', 0.0)):
            rows.append((name, unit, m, getattr(left.value, attr), getattr(left.std, attr), getattr(right.value, attr),
                         getattr(right.std, attr)))
    if cal.geometry:
        g, s = cal.geometry.value, cal.geometry.std
        r_model = model.robot.wheel_radius_m
        rows.append(('wheel_radius_m', 'm', r_model, g.radius_left_m, s.radius_left_m, g.radius_right_m,
                     s.radius_right_m))
    return rows


def _g(x: float) -> str:
    return f'{x:.6g}'


def params_yaml(cal: Calibration) -> str:
    """The params file: `/**: ros__parameters:` with the calibrated motor.* / robot.*, the rest as comments."""
    values, gains = model_values(cal), calibrated_gains(cal)
    lines = [f'{HEADER} from {len(cal.bags)} bag(s): ' + ', '.join(cal.bags),
             '# Load with `evarobot sim --params FILE` or `--ros-args --params-file FILE`. The model has one',
             '# motor for both wheels: its values are the means of the wheels; a wheel\'s radius is',
             '# wheel_radius_m (their mean) x its multiplier (each wheel and every standard deviation below,',
             '# as comments).',
             '/**:', '  ros__parameters:']
    if not values and not gains:
        lines[-1] += ' {}'
    sections: dict[str, list[str]] = {}
    for name, (value, std, how) in values.items():
        section, key = name.split('.', 1)
        sections.setdefault(section, []).append(f'      {key}: {float(value)!r}  # std {_g(std)} ({how})')
    for key, value in gains.items():
        sections.setdefault('controller', []).append(f'      {key}: {float(value)!r}  # {GAINS_HOW}')
    for section, rows in sections.items():
        lines.append(f'    {section}:')
        lines.extend(rows)
    lines.append('# per wheel: name: model | left +- std | right +- std')
    for name, unit, m, lv, ls, rv, rs in per_wheel(cal):
        lines.append(f'#   {name} [{unit}]: {_g(m)} | {_g(lv)} +- {_g(ls)} | {_g(rv)} +- {_g(rs)}')
    if cal.geometry:
        g, s = cal.geometry.value, cal.geometry.std
        lines.append(f'#   wheel_separation_m [m]: {_g(cal.model.robot.wheel_separation_m)} | '
                     f'{_g(g.separation_m)} +- {_g(s.separation_m)}')
        lines.append(f'#   UMBmark E_d = r_right / r_left = {_g(g.radius_right_m / g.radius_left_m)}; '
                     f'E_b = L / L_model = {_g(g.separation_m / cal.model.robot.wheel_separation_m)}')
    if cal.torque and not cal.torque[0].per_volt:
        lines.append('#   Coulomb friction: the model has none; plant.*.coulomb_friction_nm = wheel_coulomb / eta')
    for note in cal.notes:
        lines.append(f'# note: {note}')
    return '\n'.join(lines) + '\n'


def _rms(x: object) -> float:
    import numpy as np

    arr = np.asarray(x, np.float64)
    return float(np.sqrt(np.mean(arr**2))) if arr.size else float('nan')


def report_text(cal: Calibration) -> str:
    """The text report: what was fitted per wheel (model, left, right with std), residuals before and after."""
    lines = [f'calibrated from {len(cal.bags)} bag(s), {cal.duration_s:.1f} s of data, in {cal.seconds:.2f} s']
    lines.append(f'  {"parameter":40s} {"unit":10s} {"model":>11s} {"left":>11s} {"+-std":>9s} {"right":>11s} '
                 f'{"+-std":>9s}')
    for name, unit, m, lv, ls, rv, rs in per_wheel(cal):
        lines.append(f'  {name:40s} {unit:10s} {_g(m):>11s} {_g(lv):>11s} {_g(ls):>9s} {_g(rv):>11s} {_g(rs):>9s}')
    if cal.geometry:
        g, s = cal.geometry.value, cal.geometry.std
        lines.append(f'  {"wheel_separation_m":40s} {"m":10s} {_g(cal.model.robot.wheel_separation_m):>11s} '
                     f'{_g(g.separation_m):>11s} {_g(s.separation_m):>9s}')
    gains = calibrated_gains(cal)
    if gains:
        pi = cal.model.controller
        lines.append('  PI gains keeping the model\'s wheel-loop poles (model -> calibrated):')
        for side in ('left', 'right'):
            kp, ki = f'kp_{side}_v_s_per_rad', f'ki_{side}_v_per_rad'
            lines.append(f'    {side}: K_P {_g(getattr(pi, kp))} -> {_g(gains[kp])} V s/rad, '
                         f'K_I {_g(getattr(pi, ki))} -> {_g(gains[ki])} V/rad')
    lines.append('  residual RMS before -> after calibration:')
    if cal.armature:
        for fit in cal.armature:
            lines.append(f'    armature voltage, {fit.wheel}: {_rms(fit.residual_before_v):.4g} -> '
                         f'{_rms(fit.residual_after_v):.4g} V ({fit.rows} steps)')
    if cal.torque:
        for tf in cal.torque:
            lines.append(f'    wheel torque, {tf.wheel}: {_rms(tf.residual_before_nm):.4g} -> '
                         f'{_rms(tf.residual_after_nm):.4g} N m ({tf.rows} windows)')
    if cal.geometry:
        lines.append(f'    odometry position error vs reference: {_rms(cal.geometry.error_before_m):.4g} -> '
                     f'{_rms(cal.geometry.error_after_m):.4g} m RMS')
    for note in cal.notes:
        lines.append(f'  note: {note}')
    return '\n'.join(lines)
