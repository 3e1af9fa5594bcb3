"""Allocation-free 3x3 inverse and quadratic form for the estimator kernels (row-major length-9 slices)."""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel._jit import kernel


@kernel
def inv3(a: np.ndarray, out: np.ndarray) -> float:
    """Write the inverse of the 3x3 matrix `a` into `out`; returns det(a) (out untouched if det is 0)."""
    c00 = a[4] * a[8] - a[5] * a[7]
    c01 = a[5] * a[6] - a[3] * a[8]
    c02 = a[3] * a[7] - a[4] * a[6]
    det = a[0] * c00 + a[1] * c01 + a[2] * c02
    if det == 0.0 or not np.isfinite(det):
        return 0.0
    inv = 1.0 / det
    out[0] = c00 * inv
    out[1] = (a[2] * a[7] - a[1] * a[8]) * inv
    out[2] = (a[1] * a[5] - a[2] * a[4]) * inv
    out[3] = c01 * inv
    out[4] = (a[0] * a[8] - a[2] * a[6]) * inv
    out[5] = (a[2] * a[3] - a[0] * a[5]) * inv
    out[6] = c02 * inv
    out[7] = (a[1] * a[6] - a[0] * a[7]) * inv
    out[8] = (a[0] * a[4] - a[1] * a[3]) * inv
    return det


@kernel
def quadratic3(d0: float, d1: float, d2: float, m: np.ndarray) -> float:
    """d' M d for the 3x3 matrix `m` (row-major), summed row by row."""
    return (d0 * (m[0] * d0 + m[1] * d1 + m[2] * d2) + d1 * (m[3] * d0 + m[4] * d1 + m[5] * d2)
            + d2 * (m[6] * d0 + m[7] * d1 + m[8] * d2))
