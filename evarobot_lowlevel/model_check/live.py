"""The check in the estimator node: fed each sample it uses, read at each /diagnostics."""

from __future__ import annotations

from evarobot_lowlevel.model_check.check import ModelArmature, ModelCheck, check_armature
from evarobot_lowlevel.model_check.electrical import RunningArmature
from evarobot_lowlevel.model_check.signals import WHEELS


class LiveCheck:
    """Running armature fits of both wheels, for the voltages of each sample as paired and one sample later
    (a graph may deliver each /wheel_voltage after the joint_states it belongs to); the better one is read."""

    def __init__(self, model: ModelArmature, torque_per_a: float) -> None:
        """Start empty for the model's armature; effort / `torque_per_a` is the current."""
        self.model = model
        self.per_a = torque_per_a
        self.fits = {timing: {w: RunningArmature() for w in WHEELS} for timing in ('paired', 'later')}
        self.prev: tuple[float, ...] | None = None  # previous sample: currents, speeds, mean voltages
        self.row: tuple[tuple[float, float, float], ...] | None = None  # the latest row's (i_j, i_j-1, w) per wheel

    def add(self, vel_l: float, vel_r: float, eff_l: float | None, eff_r: float | None,
            volt_sums: tuple[float, float, int]) -> None:
        """One sample: wheel speeds, efforts (None: without), the /wheel_voltage sums and count since the last."""
        if eff_l is None or eff_r is None or not volt_sums[2]:
            self.prev = self.row = None
            return
        cur = (eff_l / self.per_a, eff_r / self.per_a, vel_l, vel_r, volt_sums[0] / volt_sums[2],
               volt_sums[1] / volt_sums[2])
        prev, self.prev = self.prev, cur
        if prev is None:
            self.row = None
            return
        row = tuple((cur[col], prev[col], 0.5 * (cur[2 + col] + prev[2 + col])) for col in range(2))
        for col, wheel in enumerate(WHEELS):
            self.fits['paired'][wheel].add_one(*row[col], cur[4 + col])
            if self.row is not None:  # the previous row with this sample's voltage
                self.fits['later'][wheel].add_one(*self.row[col], cur[4 + col])
        self.row = row

    def check(self) -> ModelCheck:
        """The verdict of the better-fitting timing."""
        results = [check_armature({w: f.estimate() for w, f in fits.items()}, self.model)
                   for fits in self.fits.values()]
        with_noise = [r for r in results if r.noise_v]
        return min(with_noise, key=lambda r: sum(r.noise_v)) if with_noise else results[0]

    def diagnostic_values(self, mass_kg: float, mass_std_kg: float, inertia_kg_m2: float,
                          inertia_std_kg_m2: float) -> tuple[ModelCheck, dict[str, str]]:
        """The check and its /diagnostics values: model_mismatch_flagged, model_mismatch, and when flagged
        mass_std_kg and inertia_std_kg_m2 widened (`ModelCheck.widened_std`, torque from effort)."""
        chk = self.check()
        values = {'model_mismatch_flagged': str(chk.flagged).lower(), 'model_mismatch': chk.message}
        if chk.flagged:
            values['mass_std_kg'] = repr(chk.widened_std(mass_std_kg, mass_kg, 'effort'))
            values['inertia_std_kg_m2'] = repr(chk.widened_std(inertia_std_kg_m2, inertia_kg_m2, 'effort'))
        return chk, values
