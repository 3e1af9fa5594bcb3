"""The re-estimation of one bag (what `evarobot estimate BAG` computes before it writes) and its table row."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from evarobot_lowlevel.errors import ParameterError

if TYPE_CHECKING:  # the command checks its outputs before it imports what costs time
    from evarobot_lowlevel.bag.reader import BagData
    from evarobot_lowlevel.model_check.check import ModelCheck
    from evarobot_lowlevel.replay.checks import Checked
    from evarobot_lowlevel.replay.estimate import Reestimate
    from evarobot_lowlevel.sim.params import Scenario

Bar = Callable[[str], Callable[[int, int], None]] | None  # label -> progress callback, or no bars


@dataclasses.dataclass
class Reestimated:
    """One bag re-estimated: the bag read, the run's result and everything the command reports about it."""

    bag: BagData
    scenario: Scenario
    origin: str  # where the estimator mode came from
    result: Reestimate
    checked: Checked
    check: ModelCheck
    unreliable: list[str]


@dataclasses.dataclass(frozen=True)
class EstimateOptions:
    """The settings of `evarobot estimate` that change the estimates (the same for every bag)."""

    estimator: str | None = None
    forgetting: float | None = None
    params: str | None = None


def reestimate(src: Path, options: EstimateOptions, *, copy: bool, bar: Bar = None) -> Reestimated:
    """Read `src`, run the estimator over its /joint_states, check the model; BagError on a bad bag."""
    from evarobot_lowlevel.model_check.report import bag_check, widened_estimates
    from evarobot_lowlevel.parameters import read_yaml
    from evarobot_lowlevel.replay.checks import check_bag, estimate_segments
    from evarobot_lowlevel.replay.estimate import joint_states_rate_hz, read_input, recorded_mode, run_estimator
    from evarobot_lowlevel.replay.inputs import estimator_inputs
    from evarobot_lowlevel.sim.params import load_scenario

    scenario = load_scenario(options.params) if options.params else load_scenario(None)
    bag = read_input(src, copy=copy, progress=bar('reading') if bar else None)
    overrides: dict[str, object] = {}
    mode, origin = options.estimator, '--estimator'
    if mode is None:
        mode, origin = recorded_mode(bag), "the bag's /diagnostics"
        if mode is None:
            mode, origin = scenario.estimator.mode, '--params' if options.params else 'default'
    overrides['estimator.mode'] = mode
    rate = joint_states_rate_hz(bag)
    rate_note = None
    if rate is not None and abs(rate - scenario.joint_states.rate_hz) > 1e-3 * rate:
        if options.params and 'joint_states.rate_hz' in read_yaml(options.params):
            rate_note = (f'/joint_states come at {rate:g} Hz, --params says joint_states.rate_hz = '
                         f'{scenario.joint_states.rate_hz:g}: using --params')
        else:
            overrides['joint_states.rate_hz'] = rate
            rate_note = f'joint_states.rate_hz = {rate:g} from the bag\'s stamps'
    if options.forgetting is not None:
        overrides['estimator.paper.forgetting_factor'] = options.forgetting
    try:
        scenario = scenario.with_overrides(overrides)
    except ParameterError as err:
        if str(err).startswith('estimator.paper.forgetting_factor') and options.forgetting is not None:
            raise ParameterError(f'--forgetting: {err}') from None
        raise
    checked = check_bag(bag, require_wheels=True)
    result = estimate_segments(bag, scenario, checked, run_estimator, progress=bar('estimating') if bar else None)
    if rate_note:
        result.notes.append(rate_note)
    inp = estimator_inputs(bag)
    check, rows = bag_check(inp, scenario)  # the model's armature against the bag's current and voltage
    if check.flagged:  # the stds carry the payload error the misfit implies (docs/plant_mismatch.md)
        result.estimates = widened_estimates(result.estimates, result.t_ns, int(inp['stamp_ns'][0]), rows, scenario)
    if options.forgetting is not None and mode != 'paper':
        result.notes.append('--forgetting only affects paper mode')
    final = result.estimates[-1]
    unreliable = list(checked.unreliable)
    if result.samples and final.rejected > result.samples / 2:
        unreliable.append(f'{final.rejected} of {result.samples} samples rejected')
    return Reestimated(bag, scenario, origin, result, checked, check, unreliable)


def recorded_payload_kg(bag: BagData) -> float | None:
    """The payload the last recorded /diagnostics report, if any."""
    recorded = bag.get('/diagnostics')
    if recorded is None or 'payload_kg' not in recorded.cols:
        return None
    return float(recorded.cols['payload_kg'][-1])


# column -> Arrow type name; every row has these (None where not known)
ESTIMATE_COLUMNS = {
    'joint_states': 'int64', 'estimator': 'string', 'estimator_from': 'string', 'estimates': 'int64',
    'payload_kg': 'float64', 'payload_half_width_95_kg': 'float64', 'inertia_kg_m2': 'float64', 'd_m': 'float64',
    'rejected': 'int64', 'model_mismatch_flagged': 'bool', 'recorded_payload_kg': 'float64',
    'unreliable': 'string', 'warnings': 'int64', 'notes': 'string',
}


def estimate_row(path: Path, options: EstimateOptions) -> dict[str, Any]:
    """One bag's row of the many-bags table of `evarobot estimate` (BagError on a bad bag)."""
    done = reestimate(path, options, copy=False)
    final = done.result.estimates[-1]
    return {'joint_states': done.result.samples, 'estimator': done.scenario.estimator.mode,
            'estimator_from': done.origin, 'estimates': len(done.result.estimates),
            'payload_kg': float(final.payload_kg), 'payload_half_width_95_kg': float(1.96 * final.mass_std_kg),
            'inertia_kg_m2': float(final.inertia_kg_m2), 'd_m': float(final.d_m), 'rejected': int(final.rejected),
            'model_mismatch_flagged': bool(done.check.flagged), 'recorded_payload_kg': recorded_payload_kg(done.bag),
            'unreliable': '; '.join(done.unreliable) or None, 'warnings': len(done.checked.warnings),
            'notes': '; '.join(done.result.notes) or None}
