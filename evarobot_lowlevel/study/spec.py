"""The study file (YAML): base parameters, cases, payloads, seeds, duration and metrics, validated."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.parameters import load_strict_yaml
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.study.metrics import Metric, parse_metric

KEYS = ('name', 'base', 'cases', 'payloads', 'seeds', 'duration_s', 'metrics', 'chunk_size', 'log_rate_hz')
# set by the study itself, so not allowed in base: or a case
RESERVED = {'payload.mass_kg': 'payloads:', 'disturbance.seed': 'seeds:', 'sim.duration_s': 'duration_s:'}
MAX_RUNS = 10_000_000
DEFAULT_CHUNK = 16


@dataclasses.dataclass(frozen=True)
class Case:
    """A named set of overrides over the base parameters."""

    name: str
    overrides: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class Study:
    """A validated study: every case x payload x seed is one run of `duration_s`."""

    name: str
    base: dict[str, Any]
    cases: list[Case]
    payloads_kg: list[float]
    seeds: list[int]
    duration_s: float
    metrics: list[Metric]
    chunk_size: int = DEFAULT_CHUNK
    log_rate_hz: float = 10.0

    @property
    def runs(self) -> int:
        """Number of runs."""
        return len(self.cases) * len(self.payloads_kg) * len(self.seeds)

    def scenario(self, case: Case, payload_kg: float, seed: int) -> Scenario:
        """The scenario of one run."""
        return Scenario().with_overrides(self.overrides(case, payload_kg, seed))

    def overrides(self, case: Case, payload_kg: float, seed: int) -> dict[str, Any]:
        """Dotted parameters of one run: base, then the case, then payload, seed and duration."""
        return {**self.base, **case.overrides, 'payload.mass_kg': payload_kg, 'disturbance.seed': seed,
                'sim.duration_s': self.duration_s}


def _number(value: Any, where: str, low: float, high: float, integer: bool = False) -> float:
    """A finite number in [low, high] (a whole one with `integer`)."""
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and low <= value <= high
    if ok and integer and value != int(value):
        ok = False
    if not ok:
        span = f'[{int(low)}, {int(high)}]' if integer else f'[{low:g}, {high:g}]'
        raise ParameterError(f'{where}: must be {"a whole number" if integer else "a number"} in {span}, got {value!r}')
    return int(value) if integer else float(value)


def _overrides(value: Any, where: str) -> dict[str, Any]:
    """A mapping of dotted names to scalars (nested mappings are flattened as in the parameter file)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ParameterError(f'{where}: expected a mapping of parameter names to values')
    flat: dict[str, Any] = {}
    for key, item in value.items():
        if not isinstance(key, str):
            raise ParameterError(f'{where}: parameter name {key!r} is not a string')
        if isinstance(item, dict):
            flat.update({f'{key}.{k}': v for k, v in _overrides(item, f'{where}.{key}').items()})
        elif isinstance(item, list):
            raise ParameterError(f'{where}: {key}: expected a single value, got a list')
        else:
            flat[key] = item
    for key in flat:
        if key in RESERVED:
            raise ParameterError(f'{where}: {key} is set by the study\'s {RESERVED[key]}')
    return flat


def _seeds(value: Any) -> list[int]:
    """seeds: a list of whole numbers, or {start: S, count: N}."""
    if isinstance(value, dict):
        extra = set(value) - {'start', 'count'}
        if extra or 'count' not in value:
            raise ParameterError('seeds: expected a list or {start: S, count: N}')
        start = int(_number(value.get('start', 0), 'seeds.start', 0, 2**32 - 1, integer=True))
        count = int(_number(value['count'], 'seeds.count', 1, MAX_RUNS, integer=True))
        if start + count - 1 > 2**32 - 1:
            raise ParameterError('seeds: the last seed is over 2^32 - 1')
        return list(range(start, start + count))
    if not isinstance(value, list) or not value:
        raise ParameterError('seeds: expected a non-empty list or {start: S, count: N}')
    seeds = [int(_number(s, f'seeds[{i}]', 0, 2**32 - 1, integer=True)) for i, s in enumerate(value)]
    if len(set(seeds)) != len(seeds):
        raise ParameterError('seeds: a seed is listed twice')
    return seeds


def _cases(value: Any) -> list[Case]:
    """cases: a mapping of names to overrides, in file order."""
    if not isinstance(value, dict) or not value:
        raise ParameterError('cases: expected a non-empty mapping of case names to overrides ({} for none)')
    cases = []
    for name, overrides in value.items():
        if not isinstance(name, str) or not name.strip() or '|' in name or '\n' in name:
            raise ParameterError(f'cases: case name {name!r} must be a non-empty one-line string without "|"')
        cases.append(Case(name.strip(), _overrides(overrides, f'cases.{name}')))
    if len({c.name for c in cases}) != len(cases):
        raise ParameterError('cases: two cases have the same name')
    return cases


def parse_study(tree: Any, origin: str = 'study') -> Study:
    """Validate a loaded study file; every error is a ParameterError of one line."""
    if not isinstance(tree, dict):
        raise ParameterError('expected a mapping with cases:, payloads:, seeds:, duration_s: and metrics:')
    for key in tree:
        if key not in KEYS:
            raise ParameterError(f'unknown key {key!r} (known: {", ".join(KEYS)})')
    for key in ('cases', 'payloads', 'seeds', 'duration_s', 'metrics'):
        if key not in tree:
            raise ParameterError(f'missing {key}:')
    name = tree.get('name', Path(origin).stem)
    if not isinstance(name, str) or not name.strip() or '\n' in name:
        raise ParameterError('name: must be a non-empty one-line string')
    base = _overrides(tree.get('base'), 'base')
    cases = _cases(tree['cases'])
    payloads = tree['payloads']
    if not isinstance(payloads, list) or not payloads:
        raise ParameterError('payloads: expected a non-empty list of masses in kg')
    payloads_kg = [_number(p, f'payloads[{i}]', 0.0, 50.0) for i, p in enumerate(payloads)]
    if len(set(payloads_kg)) != len(payloads_kg):
        raise ParameterError('payloads: a payload is listed twice')
    seeds = _seeds(tree['seeds'])
    duration_s = _number(tree['duration_s'], 'duration_s', 0.001, 3600.0)
    metrics_in = tree['metrics']
    if not isinstance(metrics_in, list) or not metrics_in:
        raise ParameterError('metrics: expected a non-empty list')
    metrics = [parse_metric(m, f'metrics[{i}]') for i, m in enumerate(metrics_in)]
    names = [m.name for m in metrics]
    if len(set(names)) != len(names):
        raise ParameterError('metrics: two metrics have the same name (give one a name:)')
    for i, metric in enumerate(metrics):
        if dict(metric.params).get('from_s', 0.0) >= duration_s:
            raise ParameterError(f'metrics[{i}]: from_s {dict(metric.params)["from_s"]:g} s is not before the end '
                                 f'of the runs (duration_s {duration_s:g})')
    chunk = int(_number(tree.get('chunk_size', DEFAULT_CHUNK), 'chunk_size', 1, 4096, integer=True))
    rate = _number(tree.get('log_rate_hz', 10.0), 'log_rate_hz', 0.01, 1000.0)
    study = Study(name.strip(), base, cases, payloads_kg, seeds, duration_s, metrics, chunk, rate)
    if study.runs > MAX_RUNS:
        raise ParameterError(f'{study.runs} runs: at most {MAX_RUNS} in one study')
    for case in cases:  # every case must be a valid scenario (the first payload and seed stand for the rest)
        for payload in payloads_kg:
            try:
                study.scenario(case, payload, seeds[0])
            except ParameterError as err:
                raise ParameterError(f'cases.{case.name}: {err}') from None
    return study


def load_study(path: str | Path) -> Study:
    """Read and validate a study file; errors name the file and fit on one line."""
    path = Path(path)
    tree = load_strict_yaml(path, 'study file')
    try:
        return parse_study(tree, str(path))
    except ParameterError as err:
        raise ParameterError(f'{path}: {err}') from None
