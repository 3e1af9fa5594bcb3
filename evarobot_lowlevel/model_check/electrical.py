"""A running least-squares fit of one wheel's armature equation, with its covariance and noise level.

With the voltage e_j held over [t_j-1, t_j) (the driver's zero-order hold) and the wheel speed nearly
constant over it, L di/dt = e - R i - eta K_b w solves exactly to
    e_j = c1 i_j + c0 i_j-1 + k w_j,   c1 = R / (1 - a),  c0 = -a R / (1 - a),  a = exp(-R h / L),
so R = c1 + c0, eta K_b = k (the back-emf per wheel rad/s) and a = -c0 / c1. The fit keeps only the
sums of the normal equations (3 x 3), so it runs in constant memory over a whole run or a live stream.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
WIDTH = 3  # regressors: i_j, i_j-1, w_j


@dataclasses.dataclass(frozen=True)
class ArmatureEstimate:
    """One wheel's fitted R_a (ohm) and eta K_b (V s/rad per wheel rad/s), their standard deviations and
    correlation, the residual voltage's standard deviation (V) and the rows fitted."""

    resistance_ohm: float
    resistance_std_ohm: float
    emf_v_s_per_rad: float
    emf_std_v_s_per_rad: float
    correlation: float
    noise_v: float
    rows: int


class RunningArmature:
    """Sums X'X, X'e, e'e of the rows (i_j, i_j-1, w_j) -> e_j; `estimate()` solves them at any time."""

    def __init__(self) -> None:
        """An empty fit."""
        self.xx = np.zeros((WIDTH, WIDTH))
        self.xy = np.zeros(WIDTH)
        self.yy = 0.0
        self.rows = 0
        self._single = [0.0] * (WIDTH * (WIDTH + 1) // 2 + WIDTH + 1)  # add_one's sums, folded by estimate()

    def add(self, current_a: Array, current_prev_a: Array, speed_rad_s: Array, voltage_v: Array) -> None:
        """Add rows (arrays of one length; rows with a non-finite value are left out)."""
        x = np.column_stack([current_a, current_prev_a, speed_rad_s]).astype(np.float64)
        y = np.asarray(voltage_v, np.float64)
        ok = np.all(np.isfinite(x), axis=1) & np.isfinite(y)
        x, y = x[ok], y[ok]
        with np.errstate(all='ignore'):  # absurd values overflow to inf: estimate() then gives None
            self.xx += x.T @ x
            self.xy += x.T @ y
            self.yy += float(y @ y)
        self.rows += int(ok.sum())

    def add_one(self, current_a: float, current_prev_a: float, speed_rad_s: float, voltage_v: float) -> None:
        """Add one row (left out when not finite): the live node's per-sample call, in plain floats."""
        x0, x1, x2, y = current_a, current_prev_a, speed_rad_s, voltage_v
        isfinite = math.isfinite
        if not (isfinite(x0) and isfinite(x1) and isfinite(x2) and isfinite(y)):
            return
        s = self._single  # the upper triangle of x x^T row by row, then x y, then y y (WIDTH 3, unrolled)
        s[0] += x0 * x0
        s[1] += x0 * x1
        s[2] += x0 * x2
        s[3] += x1 * x1
        s[4] += x1 * x2
        s[5] += x2 * x2
        s[6] += x0 * y
        s[7] += x1 * y
        s[8] += x2 * y
        s[9] += y * y
        self.rows += 1

    def _fold(self) -> None:
        """Move the single rows' sums into the arrays."""
        s = self._single
        if not any(s):
            return
        k = 0
        for a in range(WIDTH):
            for b in range(a, WIDTH):
                self.xx[a, b] += s[k]
                if a != b:
                    self.xx[b, a] += s[k]
                k += 1
        self.xy += np.array(s[k:k + WIDTH])
        self.yy += s[-1]
        self._single = [0.0] * len(s)

    def estimate(self) -> ArmatureEstimate | None:
        """The fit of the rows so far (None: fewer than 10 rows or the regressors are collinear)."""
        self._fold()
        if self.rows < 10:
            return None
        if not (np.all(np.isfinite(self.xx)) and np.all(np.isfinite(self.xy)) and math.isfinite(self.yy)):
            return None
        scale = np.sqrt(np.diag(self.xx))
        if not np.all(scale > 0.0):
            return None
        xx_s = self.xx / np.outer(scale, scale)
        if np.linalg.cond(xx_s) > 1e12:
            return None
        inv_s = np.linalg.inv(xx_s)
        coef = inv_s @ (self.xy / scale) / scale
        sse = max(self.yy - 2.0 * coef @ self.xy + coef @ self.xx @ coef, 0.0)
        var = sse / max(self.rows - WIDTH, 1)
        cov = var * inv_s / np.outer(scale, scale)
        grad_r = np.array([1.0, 1.0, 0.0])
        var_r = float(grad_r @ cov @ grad_r)
        cov_rk = float(grad_r @ cov[:, 2])
        std_r, std_k = math.sqrt(max(var_r, 0.0)), math.sqrt(max(cov[2, 2], 0.0))
        corr = cov_rk / (std_r * std_k) if std_r > 0.0 and std_k > 0.0 else 0.0
        return ArmatureEstimate(float(coef[0] + coef[1]), std_r, float(coef[2]), std_k, corr, math.sqrt(var),
                                self.rows)
