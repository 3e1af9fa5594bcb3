"""`evarobot estimate BAG [--estimator paper|robust] [--forgetting G] [--params FILE] [--out BAG2 | --csv FILE]`.

Runs the streaming estimator over the recorded /joint_states (and /cmd_vel as the reference) and writes
its estimate topics. BAG2 also gets the input's other contract topics, copied byte for byte with their
recorded QoS, so `evarobot analyze BAG2` compares the new estimates with the truth.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from evarobot_lowlevel.commands.paths import add_overwrite, check_output, nonempty, replacing


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG, estimator settings, output."""
    parser.add_argument('bag', metavar='BAG', type=nonempty,
                        help='rosbag2 folder (or .mcap / .db3 file) with /joint_states')
    parser.add_argument('--estimator', choices=('paper', 'robust'),
                        help="estimator mode (default: the mode the bag's /diagnostics report, else --params)")
    parser.add_argument('--forgetting', type=float, metavar='G', help='paper mode: forgetting factor gamma')
    parser.add_argument('--params', metavar='FILE', type=nonempty, help='ROS-style parameter YAML (estimator, motor, robot, sim)')
    out = parser.add_mutually_exclusive_group()
    out.add_argument('--out', metavar='BAG2', type=nonempty, help='output bag (default <BAG>_estimate)')
    out.add_argument('--csv', metavar='FILE', type=nonempty, help='write time_s and every estimate field as CSV')
    add_overwrite(parser)
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), help='output bag storage (default: as BAG)')
    parser.add_argument('--estimates-only', action='store_true',
                        help='BAG2 holds only the estimate topics (no copy of the input topics)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')


def _final(label: str, est: object) -> str:
    return (f'  {label}: payload {est.payload_kg:.4f} kg +- {1.96 * est.mass_std_kg:.4f} (95 %), '  # type: ignore[attr-defined]
            f'J_t {est.inertia_kg_m2:.4f} kg m^2, d {est.d_m:.4f} m')  # type: ignore[attr-defined]


def run(args: argparse.Namespace) -> int:
    """Re-estimate, write BAG2 or the CSV, print the final estimate beside the recorded one."""
    from evarobot_lowlevel.errors import ParameterError

    if args.forgetting is not None and not math.isfinite(args.forgetting):
        raise ParameterError(f'--forgetting: {args.forgetting} is not a finite number')
    src = Path(args.bag)
    out = None if args.csv else Path(args.out) if args.out else src.with_name(f'{src.name}_estimate')
    inputs = [src] + ([args.params] if args.params else [])
    output = check_output(args.csv or out, '--csv' if args.csv else '--out', folder=not args.csv,
                          overwrite=args.overwrite, inputs=inputs)  # before any import or read that costs time
    from evarobot_lowlevel.replay.estimate import (joint_states_rate_hz, read_input, recorded_mode, run_estimator,
                                                   write_csv, write_estimate_bag)
    from evarobot_lowlevel.bag.reader import progress_bar
    from evarobot_lowlevel.parameters import read_yaml
    from evarobot_lowlevel.sim.params import load_scenario

    scenario = load_scenario(args.params) if args.params else load_scenario(None)
    show = not args.no_progress and sys.stderr.isatty()
    bag = read_input(src, copy=out is not None and not args.estimates_only,
                     progress=progress_bar('reading') if show else None)
    overrides: dict[str, object] = {}
    mode, origin = args.estimator, '--estimator'
    if mode is None:
        mode, origin = recorded_mode(bag), "the bag's /diagnostics"
        if mode is None:
            mode, origin = scenario.estimator.mode, '--params' if args.params else 'default'
    overrides['estimator.mode'] = mode
    rate = joint_states_rate_hz(bag)
    rate_note = None
    if rate is not None and abs(rate - scenario.joint_states.rate_hz) > 1e-3 * rate:
        if args.params and 'joint_states.rate_hz' in read_yaml(args.params):
            rate_note = (f'/joint_states come at {rate:g} Hz, --params says joint_states.rate_hz = '
                         f'{scenario.joint_states.rate_hz:g}: using --params')
        else:
            overrides['joint_states.rate_hz'] = rate
            rate_note = f'joint_states.rate_hz = {rate:g} from the bag\'s stamps'
    if args.forgetting is not None:
        overrides['estimator.forgetting_factor'] = args.forgetting
    try:
        scenario = scenario.with_overrides(overrides)
    except ParameterError as err:
        if str(err).startswith('estimator.forgetting_factor') and args.forgetting is not None:
            raise ParameterError(f'--forgetting: {err}') from None
        raise
    from evarobot_lowlevel.replay.checks import check_bag, estimate_segments

    checked = check_bag(bag, require_wheels=True)
    result = estimate_segments(bag, scenario, checked, run_estimator,
                               progress=progress_bar('estimating') if show else None)
    if rate_note:
        result.notes.append(rate_note)
    from evarobot_lowlevel.model_check.report import bag_check, widened_estimates
    from evarobot_lowlevel.replay.inputs import estimator_inputs

    inp = estimator_inputs(bag)
    check, rows = bag_check(inp, scenario)  # the model's armature against the bag's current and voltage
    if check.flagged:  # the stds carry the payload error the misfit implies (docs/plant_mismatch.md)
        result.estimates = widened_estimates(result.estimates, result.t_ns, int(inp['stamp_ns'][0]), rows, scenario)
    print(f'{src}: {result.samples} joint_states, {scenario.estimator.mode} estimator ({origin}), '
          f'{len(result.estimates)} estimates')
    if args.forgetting is not None and mode != 'paper':
        result.notes.append('--forgetting only affects paper mode')
    final = result.estimates[-1]
    unreliable = list(checked.unreliable)
    if result.samples and final.rejected > result.samples / 2:
        unreliable.append(f'{final.rejected} of {result.samples} samples rejected')
    print(_final('final', final) + f', rejected {final.rejected}' + (' (UNRELIABLE)' if unreliable else ''))
    print(f'  model_mismatch_flagged: {str(check.flagged).lower()}: {check.message}')
    recorded = bag.get('/diagnostics')
    if recorded is not None and 'payload_kg' in recorded.cols:
        print(f'  recorded ({recorded_mode(bag) or "?"}): payload {recorded.cols["payload_kg"][-1]:.4f} kg '
              f'(last /diagnostics)')
    with replacing([output]):
        if args.csv:
            write_csv(args.csv, result, unreliable=bool(unreliable))
            print(f'wrote {args.csv}')
        else:
            skipped = write_estimate_bag(out, bag, result, args.storage)  # type: ignore[arg-type]
            print(f'wrote {out}' + ('' if args.estimates_only else ' (input contract topics copied)'))
            if skipped and not args.estimates_only:
                result.notes.append(f'not copied (not contract topics): {", ".join(skipped)}')
    for note in result.notes:
        print(f'  note: {note}')
    for warning in checked.warnings:
        print(f'  warning: {warning}')
    if unreliable:
        print(f'  warning: the estimate is unreliable: {"; ".join(unreliable)}')
    return 0
