"""Wheel-speed transform R_r^w of eq. (7) and its inverse."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def wheel_matrix(wheel_radius_m: float, wheel_separation_m: float) -> NDArray[np.float64]:
    """R_r^w: [w_right, w_left] = R [v, w] (eq. 7)."""
    r, sep = wheel_radius_m, wheel_separation_m
    return np.array([[1.0 / r, sep / (2.0 * r)], [1.0 / r, -sep / (2.0 * r)]])


def body_matrix(wheel_radius_m: float, wheel_separation_m: float) -> NDArray[np.float64]:
    """Inverse of R_r^w: [v, w] = R^-1 [w_right, w_left] (eq. 6 definitions of v and w)."""
    r, sep = wheel_radius_m, wheel_separation_m
    return np.array([[r / 2.0, r / 2.0], [r / sep, -r / sep]])
