"""Band-limited white noise (Simulink block semantics): Gaussian samples held for one sample time."""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel.model.params import DisturbanceParams

BLOCK = 1024


class DisturbanceSource:
    """Seeded, per-wheel independent held Gaussian torque; sample j covers [j*Ts, (j+1)*Ts)."""

    def __init__(self, params: DisturbanceParams) -> None:
        """Start both wheels' streams from the seed."""
        self.params = params
        self.std_nm = params.effective_std_nm
        seeds = np.random.SeedSequence(params.seed).spawn(2)
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in seeds]
        self._samples = np.zeros((0, 2))

    def samples(self, count: int) -> np.ndarray:
        """The first `count` held samples as (count, 2) [right, left] N m (drawn lazily, reproducible)."""
        while self._samples.shape[0] < count:
            block = np.column_stack([rng.standard_normal(BLOCK) for rng in self._rngs]) * self.std_nm
            self._samples = np.vstack([self._samples, block])
        return self._samples[:count]

    def sample_index(self, time_s: float) -> int:
        """Index of the held sample in force at `time_s`."""
        return int(math.floor(time_s / self.params.sample_time_s + 1e-9))

    def at(self, time_s: float) -> tuple[float, float]:
        """Disturbance torques (right, left) N m at `time_s`."""
        if self.std_nm == 0.0:
            return 0.0, 0.0
        j = self.sample_index(time_s)
        row = self.samples(j + 1)[j]
        return float(row[0]), float(row[1])

    def for_duration(self, duration_s: float) -> np.ndarray:
        """All samples a run of `duration_s` needs (zeros when the disturbance is off)."""
        count = self.sample_index(duration_s) + 2
        if self.std_nm == 0.0:
            return np.zeros((count, 2))
        return self.samples(count).copy()
