"""Linear least squares with the coefficients' covariance (ordinary and instrumental variables)."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class LinearFit:
    """Coefficients of y = X c, their covariance and the residuals y - X c."""

    coef: Array
    cov: Array
    residual: Array

    @property
    def std(self) -> Array:
        """Standard deviation of each coefficient."""
        return np.sqrt(np.clip(np.diag(self.cov), 0.0, None))

    @property
    def rms(self) -> float:
        """Root mean square of the residuals."""
        return float(np.sqrt(np.mean(self.residual**2))) if len(self.residual) else float('nan')


def _noise_variance(residual: Array, params: int) -> float:
    """Residual variance with n - p degrees of freedom."""
    dof = max(len(residual) - params, 1)
    return float(residual @ residual) / dof


def ordinary(x: Array, y: Array) -> LinearFit:
    """Least squares y ~ X c; cov = s^2 (X'X)^-1 (columns scaled for the conditioning)."""
    scale = np.sqrt(np.sum(x * x, axis=0))
    scale[scale == 0.0] = 1.0
    xs = x / scale
    coef_s, *_ = np.linalg.lstsq(xs, y, rcond=None)
    coef = coef_s / scale
    residual = y - x @ coef
    cov_s = _noise_variance(residual, x.shape[1]) * np.linalg.pinv(xs.T @ xs)
    return LinearFit(coef, cov_s / np.outer(scale, scale), residual)


def instrumental(x: Array, z: Array, y: Array) -> LinearFit:
    """Instrumental variables y ~ X c with instruments Z (same width): c = (Z'X)^-1 Z'y.

    Consistent when X carries measurement noise that Z (e.g. the previous sample) does not share;
    cov = s^2 (Z'X)^-1 Z'Z (X'Z)^-1.
    """
    scale = np.sqrt(np.sum(x * x, axis=0))
    scale[scale == 0.0] = 1.0
    xs, zs = x / scale, z / np.where(np.sqrt(np.sum(z * z, axis=0)) == 0.0, 1.0, np.sqrt(np.sum(z * z, axis=0)))
    zx = zs.T @ xs
    coef_s = np.linalg.solve(zx, zs.T @ y)
    coef = coef_s / scale
    residual = y - x @ coef
    inv = np.linalg.inv(zx)
    cov_s = _noise_variance(residual, x.shape[1]) * inv @ (zs.T @ zs) @ inv.T
    return LinearFit(coef, cov_s / np.outer(scale, scale), residual)
