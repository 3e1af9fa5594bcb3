"""Wheel odometry of P from encoder increments (midpoint heading), as diff_drive_controller does it."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel._jit import inline_kernel
from evarobot_lowlevel.state_layouts import Layout

# Odometry state.
ODOMETRY = Layout('OD_', (
    ('OD_X', 1, 'x (m)'),
    ('OD_Y', 1, 'y (m)'),
    ('OD_YAW', 1, 'heading (rad)'),
    ('OD_PREV_L', 1, 'previous left encoder position (rad)'),
    ('OD_PREV_R', 1, 'previous right encoder position (rad)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
OD_X = 0  # 1 slot: x (m)
OD_Y = 1  # 1 slot: y (m)
OD_YAW = 2  # 1 slot: heading (rad)
OD_PREV_L = 3  # 1 slot: previous left encoder position (rad)
OD_PREV_R = 4  # 1 slot: previous right encoder position (rad)
OD_SIZE = 5
# --- end of generated ---


def odometry_state(x_m: float, y_m: float, yaw_rad: float, pos_l_rad: float, pos_r_rad: float) -> NDArray[np.float64]:
    """Start odometry at a pose with the encoders at the given readings."""
    return np.array([x_m, y_m, yaw_rad, pos_l_rad, pos_r_rad])


@inline_kernel
def odometry_update(od: np.ndarray, pos_l: float, pos_r: float, r: float, sep: float, k_l: float,
                    k_r: float) -> None:
    """Integrate the pose in `od` from the new encoder readings (left, right, rad); wheel radii r k_l, r k_r."""
    d_l = (pos_l - od[OD_PREV_L]) * k_l
    d_r = (pos_r - od[OD_PREV_R]) * k_r
    od[OD_PREV_L] = pos_l
    od[OD_PREV_R] = pos_r
    ds = 0.5 * r * (d_r + d_l)
    dyaw = r * (d_r - d_l) / sep
    od[OD_X] += ds * math.cos(od[OD_YAW] + 0.5 * dyaw)
    od[OD_Y] += ds * math.sin(od[OD_YAW] + 0.5 * dyaw)
    od[OD_YAW] += dyaw
