"""Per-run figures of a study: each metric kind maps one robot of a batch to one number."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.sim.log import EstimateLog, TrueInertia


@dataclasses.dataclass(frozen=True)
class RunView:
    """What a metric sees of one run: its estimates, its truth segments and its tracking figures."""

    estimates: EstimateLog
    truth: list[TrueInertia]
    tracking_rms_m: float
    tracking_max_m: float
    saturated_share: float


def true_payload_kg(truth: list[TrueInertia], time_s: np.ndarray) -> np.ndarray:
    """The true payload at each time (the last truth segment started at or before it)."""
    starts = np.array([seg.time_s for seg in truth])
    values = np.array([seg.payload_kg for seg in truth])
    index = np.searchsorted(starts, time_s, side='right') - 1
    return values[np.clip(index, 0, len(values) - 1)]


def _late(run: RunView, from_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Estimated and true payload of the samples at or after `from_s`."""
    est = run.estimates
    keep = est.time_s >= from_s - 1e-9
    return est.payload_kg[keep], true_payload_kg(run.truth, est.time_s[keep])


def _final_error(run: RunView) -> float:
    est = run.estimates
    return float(abs(est.payload_kg[-1] - true_payload_kg(run.truth, est.time_s[-1:])[0]))


def _max_error(run: RunView, from_s: float) -> float:
    est, truth = _late(run, from_s)
    return float(np.max(np.abs(est - truth))) if len(est) else float('nan')


def _within_share(run: RunView, tol_kg: float, from_s: float) -> float:
    est, truth = _late(run, from_s)
    return float(np.mean(np.abs(est - truth) <= tol_kg)) if len(est) else float('nan')


def _all_within(run: RunView, tol_kg: float, from_s: float) -> float:
    est, truth = _late(run, from_s)
    return float(bool(len(est)) and bool(np.all(np.abs(est - truth) <= tol_kg)))


def _interval_holds(run: RunView, z: float) -> float:
    est = run.estimates
    return float(_final_error(run) <= z * est.mass_std_kg[-1])


def _final_inertia_error(run: RunView) -> float:
    return float(run.estimates.inertia_kg_m2[-1] / run.truth[-1].inertia_kg_m2 - 1.0)


@dataclasses.dataclass(frozen=True)
class Kind:
    """A metric kind: its function, parameters (name -> (low, high)), default summary and doc."""

    func: Callable[..., float]
    params: dict[str, tuple[float, float]]
    summary: tuple[str, ...]
    doc: str
    label: Callable[..., str]


_FROM = (0.0, 3600.0)
_TOL = (0.0, 100.0)
KINDS: dict[str, Kind] = {
    'final_payload_error_kg': Kind(_final_error, {}, ('median', 'max'), '|payload estimate - truth| at the end (kg)',
                                   lambda: 'final payload error kg'),
    'max_payload_error_kg': Kind(_max_error, {'from_s': _FROM}, ('median', 'max'),
                                 'worst |payload error| from from_s on (kg)',
                                 lambda from_s: f'worst payload error kg from {from_s:g} s'),
    'within_share': Kind(_within_share, {'tol_kg': _TOL, 'from_s': _FROM}, ('mean', 'min'),
                         'share of the samples from from_s on within +-tol_kg of the truth',
                         lambda tol_kg, from_s: f'share of samples within ±{tol_kg:g} kg from {from_s:g} s'),
    'all_within': Kind(_all_within, {'tol_kg': _TOL, 'from_s': _FROM}, ('count',),
                       '1 when every sample from from_s on is within +-tol_kg of the truth, else 0',
                       lambda tol_kg, from_s: f'runs within ±{tol_kg:g} kg from {from_s:g} s'),
    'interval_holds': Kind(_interval_holds, {'z': (0.0, 100.0)}, ('count',),
                           '1 when the final payload error is within z final standard deviations',
                           lambda z: f'final error within {z:g} std'),
    'final_inertia_error': Kind(_final_inertia_error, {}, ('median', 'max_abs'),
                                'J_t estimate / truth - 1 at the end', lambda: 'J_t error at the end'),
    'tracking_rms_mm': Kind(lambda run: 1000.0 * run.tracking_rms_m, {}, ('median', 'max'),
                            'RMS tracking error (mm)', lambda: 'tracking RMS mm'),
    'tracking_max_mm': Kind(lambda run: 1000.0 * run.tracking_max_m, {}, ('median', 'max'),
                            'largest tracking error (mm)', lambda: 'tracking max mm'),
    'saturated_share': Kind(lambda run: run.saturated_share, {}, ('mean', 'max'),
                            'share of the steps with a saturated voltage', lambda: 'saturated share'),
}
DEFAULTS = {'z': 1.96}

# name -> (function of the values, how its result is printed)
SUMMARIES: dict[str, Callable[[np.ndarray], float]] = {
    'mean': lambda v: float(np.mean(v)),
    'median': lambda v: float(np.median(v)),
    'min': lambda v: float(np.min(v)),
    'max': lambda v: float(np.max(v)),
    'max_abs': lambda v: float(np.max(np.abs(v))),
    'std': lambda v: float(np.std(v)),
    'p05': lambda v: float(np.percentile(v, 5)),
    'p95': lambda v: float(np.percentile(v, 95)),
    'count': lambda v: float(np.sum(v >= 0.5)),
}


@dataclasses.dataclass(frozen=True)
class Metric:
    """One column of the results: a kind, its parameters, its column name and its summary."""

    name: str
    kind: str
    params: tuple[tuple[str, float], ...]
    summary: tuple[str, ...]

    def compute(self, run: RunView) -> float:
        """This metric of one run."""
        return KINDS[self.kind].func(run, **dict(self.params))

    def definition(self) -> dict[str, Any]:
        """JSON-ready definition (part of a chunk's hash)."""
        return {'name': self.name, 'kind': self.kind, 'params': dict(self.params)}


def parse_metric(entry: Any, where: str) -> Metric:
    """A metric entry: a kind name, or {kind:, its parameters, optional name:, summary: [...]}."""
    if isinstance(entry, str):
        entry = {'kind': entry}
    if not isinstance(entry, dict):
        raise ParameterError(f'{where}: expected a kind name or a mapping with kind:')
    entry = dict(entry)
    kind = entry.pop('kind', None)
    if kind not in KINDS:
        raise ParameterError(f'{where}: unknown metric kind {kind!r} (known: {", ".join(KINDS)})')
    spec = KINDS[kind]
    name = entry.pop('name', None)
    summary = entry.pop('summary', list(spec.summary))
    params: dict[str, float] = {}
    for key, (low, high) in spec.params.items():
        value = entry.pop(key, DEFAULTS.get(key))
        if value is None:
            raise ParameterError(f'{where}: {kind} needs {key}')
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
            raise ParameterError(f'{where}: {key} must be a number in [{low:g}, {high:g}], got {value!r}')
        params[key] = float(value)
    if entry:
        raise ParameterError(f'{where}: unknown key {next(iter(entry))!r} for {kind} '
                             f'(known: kind, name, summary{"".join(", " + k for k in spec.params)})')
    if name is None:
        name = spec.label(**params)
    if not isinstance(name, str) or not name.strip() or '|' in name:
        raise ParameterError(f'{where}: name must be a non-empty string without "|"')
    if isinstance(summary, str):
        summary = [summary]
    if not isinstance(summary, list) or not summary or any(s not in SUMMARIES for s in summary):
        raise ParameterError(f'{where}: summary must be a list of {", ".join(SUMMARIES)}')
    return Metric(name.strip(), kind, tuple(sorted(params.items())), tuple(summary))
