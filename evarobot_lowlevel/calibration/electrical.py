"""Armature equation per wheel: R_a, back-emf constant and L_a from current, voltage and wheel speed.

The model's armature equation (docs/model.md, eq. (1); model/dynamics.py `derivatives`) is
L di/dt = e - R i - eta K_b w. With e held over one period h (the driver's zero-order hold) and w nearly
constant over it, its exact solution is the first-order recursion
    i_j = a i_j-1 + beta e_j + gamma w_j,   a = exp(-R h / L),  beta = (1 - a) / R,  gamma = -beta eta K_b,
linear in (a, beta, gamma); R = (1 - a) / beta, eta K_b = -gamma / beta, L = -R h / ln a.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.calibration.data import WheelRecord
from evarobot_lowlevel.calibration.lsq import LinearFit, instrumental

Array = NDArray[np.float64]
WHEELS = ('left', 'right')


@dataclasses.dataclass(frozen=True)
class ArmatureValues:
    """One motor's armature: resistance, back-emf per wheel rad/s (eta K_b) and inductance, SI."""

    resistance_ohm: float
    emf_v_s_per_rad: float
    inductance_h: float


@dataclasses.dataclass(frozen=True)
class ArmatureFit:
    """A wheel's fitted armature, the standard deviations and the residual voltages (V) before and after."""

    wheel: str
    value: ArmatureValues
    std: ArmatureValues
    rows: int
    residual_before_v: Array
    residual_after_v: Array
    time_s: Array


def _recursion(values: ArmatureValues, h_s: float) -> tuple[float, float, float]:
    """(a, beta, gamma) of the recursion for armature `values` at period h."""
    a = math.exp(-values.resistance_ohm * h_s / values.inductance_h)
    beta = (1.0 - a) / values.resistance_ohm
    return a, beta, -beta * values.emf_v_s_per_rad


def _values(coef: Array, h_s: float) -> Array:
    """(R, eta K_b, L) from the recursion's (a, beta, gamma) (module docstring)."""
    a, beta, gamma = coef
    resistance = (1.0 - a) / beta
    inductance = -resistance * h_s / math.log(a) if 0.0 < a < 1.0 else float('nan')
    return np.array([resistance, -gamma / beta, inductance])


def _delta_std(coef: Array, cov: Array, h_s: float) -> Array:
    """Standard deviations of (R, eta K_b, L) by the delta method (numerical Jacobian)."""
    jac = np.zeros((3, 3))
    for k in range(3):
        step = 1e-7 * max(abs(coef[k]), 1e-12)
        up, down = coef.copy(), coef.copy()
        up[k] += step
        down[k] -= step
        jac[:, k] = (_values(up, h_s) - _values(down, h_s)) / (2.0 * step)
    return np.sqrt(np.clip(np.diag(jac @ cov @ jac.T), 0.0, None))


def residual_voltage(i_prev: Array, i_next: Array, volt: Array, w_mid: Array, values: ArmatureValues,
                     h_s: float) -> Array:
    """Applied minus predicted voltage of each step: e - [(i_j - a i_j-1) / beta + eta K_b w] (V)."""
    a, beta, _ = _recursion(values, h_s)
    return volt - ((i_next - a * i_prev) / beta + values.emf_v_s_per_rad * w_mid)


def fit_armature(records: list[WheelRecord], model: ArmatureValues) -> list[ArmatureFit]:
    """Fit both wheels' armature over every record with current and voltage at the control rate.

    Instruments (the previous step's current and speed) keep current-sensor noise from biasing a.
    Raises ValueError when no record qualifies.
    """
    usable = [r for r in records if r.current_a is not None and r.voltage_v is not None]
    if not usable:
        raise ValueError('no bag has both effort (current) and /wheel_voltage')
    h_s = float(np.median([r.period_s for r in usable]))
    fits = []
    for col, wheel in enumerate(WHEELS):
        xs, zs, ys, parts, times = [], [], [], [], []
        for rec in usable:
            i = rec.current_a[:, col]  # type: ignore[index]
            e = rec.voltage_v[:, col]  # type: ignore[index]
            w = rec.velocity_rad_s[:, col]
            w_mid = 0.5 * (w[1:] + w[:-1])
            # step j-1 -> j for j = 2 .. N-1 (row j uses instruments of step j-2 -> j-1)
            x = np.column_stack([i[1:-1], e[2:], w_mid[1:]])
            z = np.column_stack([i[:-2], e[2:], w_mid[:-1]])
            y = i[2:]
            ok = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(z), axis=1) & np.isfinite(y)
            xs.append(x[ok])
            zs.append(z[ok])
            ys.append(y[ok])
            parts.append((i[1:-1][ok], y[ok], e[2:][ok], w_mid[1:][ok]))
            times.append(rec.time_s[2:][ok])
        fit: LinearFit = instrumental(np.vstack(xs), np.vstack(zs), np.concatenate(ys))
        value = ArmatureValues(*_values(fit.coef, h_s))
        std = ArmatureValues(*_delta_std(fit.coef, fit.cov, h_s))
        i_prev, i_next, volt, w_mid = (np.concatenate([p[k] for p in parts]) for k in range(4))
        fits.append(ArmatureFit(wheel, value, std, len(i_next),
                                residual_voltage(i_prev, i_next, volt, w_mid, model, h_s),
                                residual_voltage(i_prev, i_next, volt, w_mid, value, h_s),
                                np.concatenate(times)))
    return fits
