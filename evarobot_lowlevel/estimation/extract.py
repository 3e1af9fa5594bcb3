"""Physical parameters from the estimators' coefficients, corrected for the reflected rotor (docs/model.md).

Vectorised: every function takes arrays of coefficient rows and returns arrays, so the simulator
can extract a whole run at once and the node one sample at a time.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.model import EstimatorModel

Array = NDArray[np.float64]
TINY = 1e-12
# The forward equation's m d enters the combination with its variance times this. Measured (streaming
# loop, 8 cases: eights of 45/60/120 s, payloads 0-15 kg at -0.2...+0.2 m, seeds 100-149): over 45-60 s
# the forward equation's error over its own std has an RMS of 0.83-1.13, the yaw equation's 0.38-0.96
# (its std is about twice too wide), so with the plain weights the combination was worse than the yaw
# equation alone in 5 of the 8 cases; with 4 it was the best of the rules tried in 7 of 8.
FORWARD_MD_VAR_FACTOR = 4.0


@dataclasses.dataclass
class Physical:
    """Physical estimates (arrays of equal shape); std is NaN where the mode gives none."""

    mass_kg: Array
    payload_kg: Array
    d_m: Array
    inertia_kg_m2: Array
    inertia_with_d_kg_m2: Array
    mass_std_kg: Array
    d_std_m: Array
    inertia_std_kg_m2: Array


def _physical(model: EstimatorModel, c_m: Array, c_d: Array, c_t: Array, c_j: Array,
              var_m: Array, var_d: Array, var_t: Array) -> Physical:
    """Common part: c_m = 1/(r m_eff), c_d = m d/m_eff, c_t = L/(2 r J_eff), c_j = m d/J_eff."""
    r, sep = model.wheel_radius_m, model.wheel_separation_m
    with np.errstate(divide='ignore', invalid='ignore'):
        m_eff = 1.0 / (r * c_m)
        mass = m_eff - model.extra_mass_kg
        d = c_d * m_eff / mass
        j_eff = sep / (2.0 * r * c_t)
        inertia = j_eff - model.extra_inertia_kg_m2
        inertia_d = mass * d / c_j - model.extra_inertia_kg_m2
        mass_std = np.sqrt(np.maximum(var_m, 0.0)) / (r * c_m * c_m)
        d_std = np.sqrt(np.maximum(var_d, 0.0)) * m_eff / mass
        inertia_std = np.sqrt(np.maximum(var_t, 0.0)) * sep / (2.0 * r * c_t * c_t)
    return Physical(mass, mass - model.robot_mass_kg, d, inertia, inertia_d, mass_std, d_std, inertia_std)


def from_paper(model: EstimatorModel, theta: Array, p_diag: Array, sse: Array, count: Array,
               gamma: float) -> Physical:
    """Paper mode: theta rows of 12 (Theta 6x2 row-major), eq. (26) and the extraction after it.

    Standard deviations are the textbook RLS ones, sigma_e^2 * diag(P), with sigma_e^2 the
    forgetting-weighted mean squared prediction error: honest only for white equation errors.
    """
    h = model.period_s
    theta = np.asarray(theta).reshape(-1, 12)
    weight = (1.0 - gamma**np.maximum(count, 1.0)) / (1.0 - gamma) if gamma < 1.0 else np.maximum(count, 1.0)
    s2_v = np.asarray(sse)[..., 0] / weight
    s2_w = np.asarray(sse)[..., 1] / weight
    p_diag = np.asarray(p_diag).reshape(-1, 6)
    return _physical(
        model,
        c_m=theta[:, 4] / h,  # Theta_31 = t_s/(m r)
        c_d=theta[:, 2] / h,  # Theta_21 = t_s d (m / m_eff here)
        c_t=theta[:, 11] / h,  # Theta_62 = L t_s / (2 r J_t)
        c_j=theta[:, 9] / h,  # Theta_52 = d m t_s / J_t
        var_m=s2_v * p_diag[:, 2] / h**2,
        var_d=s2_v * p_diag[:, 1] / h**2,
        var_t=s2_w * p_diag[:, 5] / h**2,
    )


@kernel
def md_of_both(c_m: float, c_d: float, c_t: float, c_j: float, var_cd: float, var_cj: float, r: float,
               sep: float) -> tuple[float, float]:
    """m d from both equations of (24), weighed by their variances, on one row: (m d, its variance).

    md_v = c_d / (r c_m), md_w = c_j L / (2 r c_t); var_v = FORWARD_MD_VAR_FACTOR var(c_d) / (r c_m)^2,
    var_w = var(c_j) (L / (2 r c_t))^2; m d = (md_v / var_v + md_w / var_w) / (1 / var_v + 1 / var_w),
    variance 1 / (1 / var_v + 1 / var_w). The errors come from the sum and the difference of the wheel
    torques, so they are independent; the yaw one is usually the better excited early in a run. Where a
    variance is not finite (or md_w is not), the other equation's value stands.
    """
    md_v, md_w = c_d / (r * c_m), c_j * sep / (2.0 * r * c_t)
    var_v, var_w = FORWARD_MD_VAR_FACTOR * var_cd / (r * c_m) ** 2, var_cj * (sep / (2.0 * r * c_t)) ** 2
    info_v = 1.0 / max(var_v, 1e-300) if (math.isfinite(var_v) and var_v > 0.0) else 0.0
    info_w = 1.0 / max(var_w, 1e-300) if (math.isfinite(var_w) and var_w > 0.0 and math.isfinite(md_w)) else 0.0
    total = info_v + info_w
    if total > 0.0:
        return (info_v * md_v + info_w * (md_w if info_w > 0.0 else 0.0)) / max(total, 1e-300), 1.0 / max(total, 1e-300)
    return md_v, var_v


@kernel
def _md_rows(c_m: Array, c_d: Array, c_t: Array, c_j: Array, var_cd: Array, var_cj: Array, r: float, sep: float,
             md: Array, var: Array) -> None:
    for i in range(md.shape[0]):
        md[i], var[i] = md_of_both(c_m[i], c_d[i], c_t[i], c_j[i], var_cd[i], var_cj[i], r, sep)


def combined_md(c_m: Array, c_d: Array, c_t: Array, c_j: Array, var_d: Array, var_j: Array, r: float,
                sep: float) -> tuple[Array, Array]:
    """m d from both equations of (24) for arrays of rows (`md_of_both` on each): (m d, its variance)."""
    arrays = np.broadcast_arrays(c_m, c_d, c_t, c_j, var_d, var_j)
    shape = arrays[0].shape
    cols = [np.ascontiguousarray(a, dtype=np.float64).ravel() for a in arrays]
    md, var = np.empty(cols[0].shape[0]), np.empty(cols[0].shape[0])
    _md_rows(*cols, float(r), float(sep), md, var)
    return md.reshape(shape), var.reshape(shape)


def from_robust(model: EstimatorModel, theta_v: Array, theta_w: Array, cov_v: Array, cov_w: Array) -> Physical:
    """Robust mode: theta_v = (c_v, c_d, c_m), theta_w = (c_w, c_j, c_t); cov rows of 9 (3x3).

    d comes from m d of both equations (`combined_md`), so its variance is that of the combination.
    """
    tv = np.asarray(theta_v).reshape(-1, 3)
    tw = np.asarray(theta_w).reshape(-1, 3)
    cv = np.asarray(cov_v).reshape(-1, 9)
    cw = np.asarray(cov_w).reshape(-1, 9)
    c_m, c_t, r = tv[:, 2], tw[:, 2], model.wheel_radius_m
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        md, var_md = combined_md(c_m, tv[:, 1], c_t, tw[:, 1], cv[:, 4], cw[:, 4], r, model.wheel_separation_m)
        # the same m d as c_d' m_eff: c_d' = m d r c_m, var(c_d') = var(m d) (r c_m)^2
        c_d, var_d = md * r * c_m, var_md * (r * c_m) ** 2
    return _physical(model, c_m=c_m, c_d=c_d, c_t=c_t, c_j=tw[:, 1],
                     var_m=cv[:, 8], var_d=var_d, var_t=cw[:, 8])


# Fields that stand or fall together, and the test of the group's validity.
_GROUPS = (
    (('mass_kg', 'payload_kg', 'mass_std_kg'), 'mass_kg'),
    (('inertia_kg_m2', 'inertia_std_kg_m2'), 'inertia_kg_m2'),
    (('d_m', 'd_std_m'), 'd_m'),
)


def _forward_fill(value: Array, ok: Array, fallback: Array | float) -> Array:
    """Rows where `ok` is False take the last earlier valid row, or `fallback` before the first one."""
    if bool(np.all(ok)):
        return value
    index = np.where(ok, np.arange(len(value)), -1)
    np.maximum.accumulate(index, out=index)
    filled = value[np.maximum(index, 0)]
    return np.where(index >= 0, filled, fallback)


def is_physical(raw: Physical) -> NDArray[np.bool_]:
    """Per row: whether an unsanitised estimate is physical (finite mass and J_t above TINY, finite d)."""
    m, j = raw.mass_kg, raw.inertia_kg_m2
    with np.errstate(invalid='ignore'):
        return np.isfinite(m) & (m > TINY) & np.isfinite(j) & (j > TINY) & np.isfinite(raw.d_m)


def sanitise(current: Physical, last_good: Physical | None, model: EstimatorModel) -> tuple[Physical, bool]:
    """Replace non-finite or non-physical values by the last good ones; never a negative payload.

    Each group (mass, inertia, CoM offset) stands on its own: an inertia that is not physical yet
    does not throw a good mass estimate back to the prior. A bad row takes the group's last good
    row of the same array, else `last_good` (the previous call), else the robot without payload.
    A payload below 0 is reported as 0 and the mass with it as the robot's own, so mass_kg is
    always robot_mass_kg + payload_kg. The std of such a clamped row is the unclamped estimate's:
    the spread of the estimator around the raw value, of which the reported 0 is the nearest
    physical one. J_t has no such clamp: any J_t > 0 stands (the payload's share of it is not
    reported apart). Returns the cleaned estimate and whether anything had to be replaced.
    """
    fields = {f.name: np.atleast_1d(np.array(getattr(current, f.name), dtype=float))
              for f in dataclasses.fields(Physical)}
    valid = {
        'mass_kg': np.isfinite(fields['mass_kg']) & (fields['mass_kg'] > TINY),
        'inertia_kg_m2': np.isfinite(fields['inertia_kg_m2']) & (fields['inertia_kg_m2'] > TINY),
        'd_m': np.isfinite(fields['d_m']),
    }
    replaced = False
    for names, key in _GROUPS:
        ok = valid[key]
        if bool(np.all(ok)):
            continue
        replaced = True
        for name in names:
            fallback = (np.atleast_1d(getattr(last_good, name))[-1] if last_good is not None
                        else _nominal(model, name))
            fields[name] = _forward_fill(fields[name], ok, fallback)
    below = fields['payload_kg'] < 0.0
    fields['payload_kg'] = np.where(below, 0.0, fields['payload_kg'])
    fields['mass_kg'] = np.where(below, model.robot_mass_kg, fields['mass_kg'])
    with_d = fields['inertia_with_d_kg_m2']
    fields['inertia_with_d_kg_m2'] = np.where(np.isfinite(with_d) & (with_d > 0), with_d, fields['inertia_kg_m2'])
    for name in ('mass_std_kg', 'd_std_m', 'inertia_std_kg_m2'):
        fields[name] = np.where(np.isfinite(fields[name]), fields[name], 1e6)
    return Physical(**fields), replaced


def _nominal(model: EstimatorModel, name: str) -> float:
    """Value of a field for the robot without payload (the fallback before any good estimate)."""
    return {
        'mass_kg': model.robot_mass_kg,
        'payload_kg': 0.0,
        'd_m': -model.robot_com_x_m,
        'inertia_kg_m2': model.robot_inertia_p_kg_m2,
        'inertia_with_d_kg_m2': model.robot_inertia_p_kg_m2,
        'mass_std_kg': 1e6,
        'd_std_m': 1e6,
        'inertia_std_kg_m2': 1e6,
    }[name]
