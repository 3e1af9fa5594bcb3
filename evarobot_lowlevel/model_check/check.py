"""Is the model's armature wrong beyond the noise? The flag, its wording, and the payload error it implies.

A parameter (R_a or eta K_b of one wheel) is flagged when its fit differs from the model's value both
by more than Z_FLAG standard deviations and by more than REL_TOL of the model's value: the first keeps
noise from flagging (FALSE_ALARM per parameter and check, for white residuals), the second keeps tiny
real differences that do not matter (and the residual's colour, which the standard deviation ignores)
from flagging. The thresholds are module constants, not parameters (docs/plant_mismatch.md, "Noticing a
wrong model").
"""

from __future__ import annotations

import dataclasses
import math
from statistics import NormalDist

from evarobot_lowlevel.model_check.electrical import ArmatureEstimate

FALSE_ALARM = 1e-6  # two-sided false-alarm probability of one parameter's test on white residuals
Z_FLAG = NormalDist().inv_cdf(1.0 - FALSE_ALARM / 2.0)  # 4.89 standard deviations
REL_TOL = 0.05  # and at least 5 % off the model's value
MIN_ROWS = 1000  # no verdict from fewer samples (10 s at 100 Hz)
EQUATION = 'armature'  # the equation tested: e = R_a i + L_a di/dt + eta K_b w
# A flagged run's noise-only std is multiplied by this: it rests on the model that the check found wrong.
# Chosen on training seeds 7000-7099 as the smallest of 1.2 / 1.3 / 1.5 with every flagged run's interval
# holding the truth at least 80 % of the time (docs/plant_mismatch.md, "The flag").
FLAGGED_STD_MARGIN = 1.5
PARAMETERS = (('R_a', 'resistance_ohm', 'resistance_std_ohm'), ('K_b', 'emf_v_s_per_rad', 'emf_std_v_s_per_rad'))


@dataclasses.dataclass(frozen=True)
class ModelArmature:
    """The model's R_a (ohm) and eta K_b (V per wheel rad/s)."""

    resistance_ohm: float
    emf_v_s_per_rad: float


@dataclasses.dataclass(frozen=True)
class ParameterCheck:
    """One wheel's parameter: fit / model - 1 (`relative`), its std, and the z of fit - model."""

    wheel: str
    parameter: str  # R_a or K_b
    relative: float
    relative_std: float
    z: float
    flagged: bool

    def text(self) -> str:
        """E.g. 'R_a left +24.8 % +- 0.30 %' (1 std)."""
        return f'{self.parameter} {self.wheel} {100 * self.relative:+.1f} % +- {100 * self.relative_std:.2f} %'


@dataclasses.dataclass(frozen=True)
class ModelCheck:
    """The verdict over both wheels: `flagged`, every parameter's figures, and a one-line message."""

    flagged: bool
    parameters: tuple[ParameterCheck, ...]
    rows: int
    noise_v: tuple[float, ...]
    note: str = ''

    @property
    def message(self) -> str:
        """'model mismatch (armature): R_a left +24.8 % +- 0.3 %, ...' or what was found."""
        hits = [p.text() for p in self.parameters if p.flagged]
        if hits:
            return f'model mismatch ({EQUATION} equation): ' + ', '.join(hits)
        if self.note:
            return self.note
        return f'{EQUATION} equation fits the model: ' + ', '.join(p.text() for p in self.parameters)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready details (the summary's `model_mismatch`)."""
        return {'flagged': self.flagged, 'equation': EQUATION, 'message': self.message, 'rows': self.rows,
                'noise_v': list(self.noise_v), 'false_alarm': FALSE_ALARM, 'z_flag': Z_FLAG, 'rel_tol': REL_TOL,
                'parameters': [dataclasses.asdict(p) for p in self.parameters]}

    def torque_scale_error(self, torque_source: str) -> float:
        """The relative torque error the flagged misfit implies for the estimator (0 when not flagged).

        Torque from effort (the model's eta K_t x the current): R_a does not enter, but K_t and K_b are one
        constant of the motor (equal in SI), so a flagged K_b misfit rho implies the torque is (1 + rho)
        times what effort says. Torque from the voltage, eta K_t (e - eta K_b w) / R_a: a flagged R_a misfit
        rho scales it by 1 / (1 + rho); the larger of that and the K_b misfit is taken.
        """
        worst = 0.0
        for p in self.parameters:
            if not p.flagged:
                continue
            if p.parameter == 'K_b':
                worst = max(worst, abs(p.relative))
            elif torque_source == 'voltage':
                worst = max(worst, abs(p.relative / (1.0 + p.relative)))
        return worst

    def widened_std(self, std: float, estimate: float, torque_source: str) -> float:
        """The std of an estimate made with the checked model: `std` itself unless the check flags; when it
        flags, `std` x FLAGGED_STD_MARGIN with |torque_scale_error| x `estimate` added in quadrature (a torque
        scale error rho changes the estimated total mass, and J_t, by about rho)."""
        if not self.flagged:
            return std
        return math.hypot(FLAGGED_STD_MARGIN * std, self.torque_scale_error(torque_source) * estimate)


def no_verdict(note: str) -> ModelCheck:
    """A check that could not be made (no current, too few samples): never flagged."""
    return ModelCheck(False, (), 0, (), note)


def check_armature(fits: dict[str, ArmatureEstimate | None], model: ModelArmature) -> ModelCheck:
    """Compare each wheel's fit with the model (keys: wheel names)."""
    checks: list[ParameterCheck] = []
    rows = min((f.rows for f in fits.values() if f is not None), default=0)
    if rows < MIN_ROWS or any(f is None for f in fits.values()):
        return no_verdict(f'{EQUATION} equation: {rows} samples with current and voltage, '
                          f'no verdict before {MIN_ROWS}')
    for wheel, fit in fits.items():
        assert fit is not None
        for name, value, std in PARAMETERS:
            ref = getattr(model, value)
            got, sd = getattr(fit, value), getattr(fit, std)
            rel = got / ref - 1.0
            z = (got - ref) / sd if sd > 0.0 else (math.inf if got != ref else 0.0)
            flagged = bool(abs(z) > Z_FLAG and abs(rel) > REL_TOL)
            checks.append(ParameterCheck(wheel, name, rel, sd / abs(ref), z, flagged))
    return ModelCheck(any(c.flagged for c in checks), tuple(checks), rows,
                      tuple(f.noise_v for f in fits.values() if f is not None))
