"""/odom's pose and twist covariances from the encoder resolution and the slip the plant implies.

The formula is in docs/conventions.md ("Odometry covariances"). Both /odom writers use it: the plant node
live and the offline bags (sim/output), so the same run gives the same covariances.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

VARIANCE_FLOOR = 1e-9  # added to every diagonal entry (m^2, rad^2, (m/s)^2, (rad/s)^2): never a zero variance
DIAGONAL = (0, 7, 14, 21, 28, 35)  # x, y, z, roll, pitch, yaw in the row-major 6 x 6 matrix
XX, YY, YAW, VX, WZ, VX_WZ, WZ_VX = 0, 7, 35, 0, 35, 5, 30


@dataclasses.dataclass(frozen=True)
class OdomNoise:
    """What the covariances depend on: encoder count step, wheel geometry, slip fraction, /odom period."""

    count_rad: float  # q = 2 pi / counts_per_rev, 0 for an ideal encoder
    wheel_radius_m: float  # r, the model's (the odometry's)
    wheel_separation_m: float  # L, the model's
    slip: float  # k: the largest relative difference of the plant's wheel radii and separation from the model's own
    period_s: float  # time between two /odom samples

    @classmethod
    def from_flat(cls, flat: Mapping[str, Any], period_s: float) -> OdomNoise:
        """From a run's flat scenario (defaults for what it lacks) and the /odom period."""
        from evarobot_lowlevel.sim.params import Scenario

        known = Scenario().to_flat()
        sc = Scenario.from_flat({name: value for name, value in flat.items() if name in known})
        cpr = sc.encoder.counts_per_rev
        r, sep = sc.robot.wheel_radius_m, sc.robot.wheel_separation_m
        wheels = sc.mismatch().wheels(sc.motor, sc.robot)
        model_radii = (r * sc.robot.right_wheel_radius_multiplier, r * sc.robot.left_wheel_radius_multiplier)
        slip = max(abs(sc.mismatch().separation_m(sc.robot) / sep - 1.0),
                   *(abs(w.radius_m / model - 1.0) for w, model in zip(wheels, model_radii)))
        return cls(2.0 * math.pi / cpr if cpr > 0 else 0.0, r, sep, slip, period_s)

    def covariances(self, v_m_s: ArrayLike, w_rad_s: ArrayLike,
                    wheel_rad: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(pose, twist) covariances, (N, 36) each, at N /odom samples: speeds v, w and the wheels' encoder
        positions (N, 2), left and right (their travel since the start, from 0 rad)."""
        v, w = np.atleast_1d(np.asarray(v_m_s, np.float64)), np.atleast_1d(np.asarray(w_rad_s, np.float64))
        wheels = np.asarray(wheel_rad, np.float64).reshape(len(v), 2)
        r, sep, k = self.wheel_radius_m, self.wheel_separation_m, self.slip
        angle_var = self.count_rad**2 / 12.0  # quantisation: uniform within one count
        travel_m = 0.5 * r * np.abs(wheels).sum(axis=1)  # d
        travel_var = r**2 * angle_var + (k * travel_m)**2  # one wheel's travel
        yaw_var = 2.0 * travel_var / sep**2
        xy_var = 0.5 * travel_var + 0.5 * travel_m**2 * yaw_var
        speed_left, speed_right = (v - 0.5 * sep * w) / r, (v + 0.5 * sep * w) / r
        count_speed_var = 2.0 * angle_var / self.period_s**2  # a count difference over one /odom period
        left_var, right_var = count_speed_var + (k * speed_left)**2, count_speed_var + (k * speed_right)**2
        pose, twist = np.zeros((len(v), 36)), np.zeros((len(v), 36))
        pose[:, XX], pose[:, YY], pose[:, YAW] = xy_var, xy_var, yaw_var
        twist[:, VX] = 0.25 * r**2 * (left_var + right_var)
        twist[:, WZ] = r**2 * (left_var + right_var) / sep**2
        twist[:, VX_WZ] = twist[:, WZ_VX] = 0.5 * r**2 * (right_var - left_var) / sep
        for cov in (pose, twist):
            cov[:, DIAGONAL] += VARIANCE_FLOOR
        return pose, twist
