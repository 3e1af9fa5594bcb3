"""Wheel radii and separation from odometry increments against an external pose reference (UMBmark-style).

Differential-drive odometry (docs/model.md, eq. (7) inverted; model/odometry.py): over an interval the
axle centre advances ds = (r_l dphi_l + r_r dphi_r) / 2 and turns dpsi = (r_r dphi_r - r_l dphi_l) / L.
Both are linear in p = (r_l, r_r, L) once the second is written r_r dphi_r - r_l dphi_l - L dpsi = 0, so
the reference's increments (ds from its displacement along the mean heading as an arc, dpsi from its yaw) give p by
least squares. The two systematic errors of Borenstein's UMBmark follow: E_d = r_r / r_l, E_b = L / L_model.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.calibration.data import WheelRecord
from evarobot_lowlevel.calibration.lsq import ordinary

Array = NDArray[np.float64]
MIN_INTERVAL_S = 0.1  # reference increments at least this long: a motion-capture pose's noise averages out
MIN_TURN_RAD = 1.0  # the reference must turn at least this much in total, else L is not identifiable


@dataclasses.dataclass(frozen=True)
class Geometry:
    """Wheel radii and separation (m)."""

    radius_left_m: float
    radius_right_m: float
    separation_m: float


@dataclasses.dataclass(frozen=True)
class GeometryFit:
    """Fitted geometry, standard deviations, and the dead-reckoning position error (m) before and after."""

    value: Geometry
    std: Geometry
    rows: int
    time_s: Array
    error_before_m: Array
    error_after_m: Array


def _increments(rec: WheelRecord) -> tuple[Array, Array, Array, Array, Array]:
    """Per reference interval: wheel increments (N, 2), ds, dpsi, mean heading, end time."""
    ref = rec.reference
    assert ref is not None
    inside = (ref.time_s >= rec.time_s[0]) & (ref.time_s <= rec.time_s[-1])
    t = ref.time_s[inside]
    keep = [0]
    for k in range(1, len(t)):
        if t[k] - t[keep[-1]] >= MIN_INTERVAL_S - 1e-9:
            keep.append(k)
    idx = np.flatnonzero(inside)[keep]
    t = ref.time_s[idx]
    phi = np.column_stack([np.interp(t, rec.time_s, rec.position_rad[:, c]) for c in range(2)])
    dphi = np.diff(phi, axis=0)
    x, y, psi = ref.x_m[idx], ref.y_m[idx], ref.yaw_rad[idx]
    mid = 0.5 * (psi[1:] + psi[:-1])
    # the chord along the mean heading, lengthened to the arc (exact for a constant curvature)
    ds = (np.diff(x) * np.cos(mid) + np.diff(y) * np.sin(mid)) / np.sinc(np.diff(psi) / (2.0 * np.pi))
    return dphi, ds, np.diff(psi), mid, t


def dead_reckoning_error(dphi: Array, ds_ref: Array, dpsi_ref: Array, start: tuple[float, float, float],
                         ref_xy: Array, geometry: Geometry) -> Array:
    """Distance (m) of odometry integrated with `geometry` from the reference, at each interval's end."""
    ds = 0.5 * (geometry.radius_left_m * dphi[:, 0] + geometry.radius_right_m * dphi[:, 1])
    dpsi = (geometry.radius_right_m * dphi[:, 1] - geometry.radius_left_m * dphi[:, 0]) / geometry.separation_m
    psi = start[2] + np.concatenate([[0.0], np.cumsum(dpsi)])
    mid = 0.5 * (psi[1:] + psi[:-1])
    x = start[0] + np.cumsum(ds * np.cos(mid))
    y = start[1] + np.cumsum(ds * np.sin(mid))
    return np.hypot(x - ref_xy[:, 0], y - ref_xy[:, 1])


def fit_geometry(records: list[WheelRecord], model: Geometry) -> GeometryFit:
    """Least squares of (r_l, r_r, L) over every record with a reference (module docstring).

    Raises ValueError when no record has a reference or the motion does not identify the geometry.
    """
    usable = [r for r in records if r.reference is not None]
    if not usable:
        raise ValueError('no bag has a pose reference')
    rows_x, rows_y, times, before, after, pieces = [], [], [], [], [], []
    turn = 0.0
    for rec in usable:
        dphi, ds, dpsi, _, t = _increments(rec)
        if len(ds) < 10:
            raise ValueError(f'{rec.path}: the reference overlaps the joint_states for less than 1 s')
        turn += float(np.sum(np.abs(dpsi)))
        rows_x.append(np.column_stack([0.5 * dphi[:, 0], 0.5 * dphi[:, 1], np.zeros(len(ds))]))
        rows_y.append(ds)
        rows_x.append(np.column_stack([-dphi[:, 0], dphi[:, 1], -dpsi]))
        rows_y.append(np.zeros(len(ds)))
        pieces.append((rec, dphi, ds, dpsi, t))
    if turn < MIN_TURN_RAD:
        raise ValueError(f'the reference turns only {turn:.2f} rad in total: the wheel separation needs turns')
    fit = ordinary(np.vstack(rows_x), np.concatenate(rows_y))
    value, std = Geometry(*fit.coef), Geometry(*fit.std)
    for rec, dphi, ds, dpsi, t in pieces:
        ref = rec.reference
        assert ref is not None
        k0 = int(np.searchsorted(ref.time_s, t[0]))
        start = (float(ref.x_m[k0]), float(ref.y_m[k0]), float(ref.yaw_rad[k0]))
        xy = np.column_stack([np.interp(t[1:], ref.time_s, ref.x_m), np.interp(t[1:], ref.time_s, ref.y_m)])
        before.append(dead_reckoning_error(dphi, ds, dpsi, start, xy, model))
        after.append(dead_reckoning_error(dphi, ds, dpsi, start, xy, value))
        times.append(t[1:])
    return GeometryFit(value, std, len(np.concatenate(rows_y)), np.concatenate(times), np.concatenate(before),
                       np.concatenate(after))
