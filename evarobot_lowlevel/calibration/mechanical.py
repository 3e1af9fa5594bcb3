"""Wheel torque per wheel: torque scale (eta K_t as the driver's current sees it), viscous and Coulomb friction.

The body equations (paper eqs. (24a), (24b); model/plant.py `general_matrices`) are
M nu' = G' tau + c(nu) with nu = (v, w), wheel speeds w_wheel = G nu, M the mass matrix of robot, payload
and reflected rotors, c the Coriolis force and moment (-m d w^2, m d v w). In wheel coordinates
    tau = M_w w_wheel' - G^-T c,   M_w = G^-T M_body G^-1 + eta^2 J_m,
and each wheel's torque is tau = s i - b w - c_C tanh(w / 0.1 rad/s) + disturbance (docs/plant_mismatch.md).
Integrated over windows of WINDOW_S (no differentiated speed):
    [M_w dw - int G^-T c]_wheel = s int i - b dphi - c_C int tanh(w / 0.1),
linear in (s, b, c_C) per wheel. Without current the same with int e: (s / R_a, s eta K_b / R_a + b, c_C).
The controller answers the disturbance with current, so current and disturbance are correlated and ordinary
least squares underestimates s and b (about 10 % on the figure eight). The commanded wheel speeds (/cmd_vel
through the model's eq. (7)) do not depend on the disturbance: with the same window sums of them as
instruments (instrumental variables) the fit is consistent.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.calibration.data import WheelRecord
from evarobot_lowlevel.calibration.geometry import Geometry
from evarobot_lowlevel.calibration.lsq import instrumental, ordinary

Array = NDArray[np.float64]
WHEELS = ('left', 'right')
WINDOW_S = 0.02  # integration window: two disturbance hold periods, nearly independent windows
COULOMB_SMOOTH_RAD_S = 0.1  # the model's Coulomb friction is c tanh(w / this) (model/kernels.py)


@dataclasses.dataclass(frozen=True)
class Body:
    """What the body equations need of the known robot: mass, CoM offset d, J about P, rotor at the wheel."""

    mass_kg: float
    d_m: float
    inertia_p_kg_m2: float
    rotor_wheel_kg_m2: float  # eta^2 J_m


@dataclasses.dataclass(frozen=True)
class WheelTorque:
    """A wheel's torque parameters: scale (N m/A, or N m/V without current), viscous (N m s/rad), Coulomb (N m)."""

    scale: float
    viscous_nm_s_per_rad: float
    coulomb_nm: float


@dataclasses.dataclass(frozen=True)
class TorqueFit:
    """A wheel's fitted torque parameters, std, and window residual torques (N m) before and after."""

    wheel: str
    per_volt: bool  # True: fitted from voltage (no current): scale = s / R_a, viscous = s eta K_b / R_a + b
    value: WheelTorque
    std: WheelTorque
    rows: int
    time_s: Array
    residual_before_nm: Array
    residual_after_nm: Array


def _g_matrix(geometry: Geometry) -> Array:
    """Wheel speeds [left, right] = G (v, w), eq. (7)."""
    rl, rr, sep = geometry.radius_left_m, geometry.radius_right_m, geometry.separation_m
    return np.array([[1.0 / rl, -0.5 * sep / rl], [1.0 / rr, 0.5 * sep / rr]])


def wheel_mass_matrix(body: Body, geometry: Geometry) -> Array:
    """M_w = G^-T diag(m, J_P) G^-1 + eta^2 J_m I ([left, right])."""
    g_inv = np.linalg.inv(_g_matrix(geometry))
    return g_inv.T @ np.diag([body.mass_kg, body.inertia_p_kg_m2]) @ g_inv + body.rotor_wheel_kg_m2 * np.eye(2)


def _cumtrapz(t: Array, y: Array) -> Array:
    """Cumulative trapezoid integral of the columns of y over t, starting at 0."""
    dt = np.diff(t)[:, None]
    return np.vstack([np.zeros((1, y.shape[1])), np.cumsum(0.5 * dt * (y[1:] + y[:-1]), axis=0)])


@dataclasses.dataclass(frozen=True)
class _Windows:
    """Window sums of one record: lhs per wheel, regressors per wheel, window mid times."""

    lhs: Array  # (W, 2)
    drive: Array  # (W, 2) int i dt (or int e dt)
    dphi: Array  # (W, 2)
    coulomb: Array  # (W, 2) int tanh(w / 0.1) dt
    duration_s: Array
    time_s: Array
    instruments: Array | None  # (W, 2, 3) per wheel: [M_w dw_cmd]_wheel, dphi_cmd, int tanh(w_cmd / 0.1)


def _windows(rec: WheelRecord, body: Body, geometry: Geometry, per_volt: bool,
             command_geometry: Geometry) -> _Windows:
    """Integrate one record's signals over consecutive windows of WINDOW_S."""
    t = rec.time_s
    step = max(1, int(round(WINDOW_S / rec.period_s)))
    edges = np.arange(0 if not per_volt else 1, len(t), step)
    w = rec.velocity_rad_s
    g_inv = np.linalg.inv(_g_matrix(geometry))
    nu = w @ g_inv.T  # (v, w) per sample
    md = body.mass_kg * body.d_m
    c_body = np.column_stack([-md * nu[:, 1] ** 2, md * nu[:, 0] * nu[:, 1]])
    c_wheel = c_body @ g_inv  # rows: G^-T c
    cum_c = _cumtrapz(t, c_wheel)
    cum_tanh = _cumtrapz(t, np.tanh(w / COULOMB_SMOOTH_RAD_S))
    if per_volt:
        assert rec.voltage_v is not None
        # voltage of row j is held over [t_j-1, t_j): a step integral, exact
        dt = np.diff(t)[:, None]
        volt = rec.voltage_v[1:]
        missing = np.concatenate([[0], np.cumsum(~np.all(np.isfinite(volt), axis=1))])
        cum_drive = np.vstack([np.zeros((1, 2)), np.cumsum(np.nan_to_num(volt) * dt, axis=0)])
    else:
        assert rec.current_a is not None
        cum_drive = _cumtrapz(t, rec.current_a)
    a, b = edges[:-1], edges[1:]
    if per_volt:  # windows with a missing voltage are left out
        full = missing[b] == missing[a]
        a, b = a[full], b[full]
    m_w = wheel_mass_matrix(body, geometry)
    lhs = (w[b] - w[a]) @ m_w.T - (cum_c[b] - cum_c[a])
    inst = None
    if rec.command_v_w is not None:
        w_cmd = rec.command_v_w @ _g_matrix(command_geometry).T  # the wheel speeds the controller is asked for
        cum_w = _cumtrapz(t, w_cmd)
        cum_tc = _cumtrapz(t, np.tanh(w_cmd / COULOMB_SMOOTH_RAD_S))
        inst = np.stack([(w_cmd[b] - w_cmd[a]) @ m_w.T, cum_w[b] - cum_w[a], cum_tc[b] - cum_tc[a]], axis=2)
    return _Windows(lhs, cum_drive[b] - cum_drive[a], rec.position_rad[b] - rec.position_rad[a],
                    cum_tanh[b] - cum_tanh[a], t[b] - t[a], 0.5 * (t[a] + t[b]), inst)


def _residual(win: _Windows, col: int, value: WheelTorque) -> Array:
    """Mean residual torque of each window (N m) for one wheel's parameters."""
    pred = value.scale * win.drive[:, col] - value.viscous_nm_s_per_rad * win.dphi[:, col] \
        - value.coulomb_nm * win.coulomb[:, col]
    return (win.lhs[:, col] - pred) / win.duration_s


def fit_torque(records: list[WheelRecord], body: Body, geometry: Geometry, model: WheelTorque,
               model_geometry: Geometry) -> list[TorqueFit]:
    """Fit both wheels' torque parameters over every record (from current if all have it, else voltage).

    `geometry` is the robot's (calibrated, or the model's without a reference); `model` and
    `model_geometry` give the residuals before calibration. Raises ValueError when nothing qualifies.
    """
    with_current = [r for r in records if r.current_a is not None]
    per_volt = not with_current
    usable = with_current or [r for r in records if r.voltage_v is not None]
    if not usable:
        raise ValueError('no bag has effort (current) or /wheel_voltage')
    wins = [_windows(r, body, geometry, per_volt, model_geometry) for r in usable]
    wins_model = [_windows(r, body, model_geometry, per_volt, model_geometry) for r in usable]
    use_iv = all(w.instruments is not None for w in wins)
    fits = []
    for col, wheel in enumerate(WHEELS):
        x = np.vstack([np.column_stack([w.drive[:, col], -w.dphi[:, col], -w.coulomb[:, col]]) for w in wins])
        y = np.concatenate([w.lhs[:, col] for w in wins])
        if use_iv:
            z = np.vstack([w.instruments[:, col, :] for w in wins])  # type: ignore[index]
            fit = instrumental(x, z, y)
        else:
            fit = ordinary(x, y)
        value, std = WheelTorque(*fit.coef), WheelTorque(*fit.std)
        before = np.concatenate([_residual(w, col, model) for w in wins_model])
        after = np.concatenate([_residual(w, col, value) for w in wins])
        fits.append(TorqueFit(wheel, per_volt, value, std, len(y), np.concatenate([w.time_s for w in wins]),
                              before, after))
    return fits
