"""`evarobot estimate BAG [--estimator paper|robust] [--forgetting G] [--params FILE] [--out BAG2 | --csv FILE]`.

With several bags (or --table) one row per bag instead, the bags as Dask tasks (commands/many_bags.py).

Runs the streaming estimator over the recorded /joint_states (and /cmd_vel as the reference) and writes
its estimate topics. BAG2 also gets the input's other contract topics, copied byte for byte with their
recorded QoS, so `evarobot analyze BAG2` compares the new estimates with the truth.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from evarobot_lowlevel.commands.many_bags import add_table_arguments, refuse, run_table, wants_table
from evarobot_lowlevel.commands.paths import add_overwrite, check_output, nonempty, replacing


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG, estimator settings, output."""
    parser.add_argument('bags', nargs='+', metavar='BAG', type=nonempty,
                        help='rosbag2 folder (or .mcap / .db3 file) with /joint_states; several, or folders of '
                             'bags: one row per bag')
    parser.add_argument('--estimator', choices=('paper', 'robust'),
                        help="estimator mode (default: the mode the bag's /diagnostics report, else --params)")
    parser.add_argument('--forgetting', type=float, metavar='G', help='paper mode: forgetting factor gamma')
    parser.add_argument('--params', metavar='FILE', type=nonempty, help='ROS-style parameter YAML (estimator, motor, robot, sim)')
    out = parser.add_mutually_exclusive_group()
    out.add_argument('--out', metavar='BAG2', type=nonempty,
                     help='output bag (default <BAG>_estimate); many bags: the table folder (default '
                          '<first BAG>_estimate_table)')
    out.add_argument('--csv', metavar='FILE', type=nonempty, help='write time_s and every estimate field as CSV')
    add_overwrite(parser)
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), help='output bag storage (default: as BAG)')
    parser.add_argument('--estimates-only', action='store_true',
                        help='BAG2 holds only the estimate topics (no copy of the input topics)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    add_table_arguments(parser)


def _final(label: str, est: object) -> str:
    return (f'  {label}: payload {est.payload_kg:.4f} kg +- {1.96 * est.mass_std_kg:.4f} (95 %), '  # type: ignore[attr-defined]
            f'J_t {est.inertia_kg_m2:.4f} kg m^2, d {est.d_m:.4f} m')  # type: ignore[attr-defined]


def run(args: argparse.Namespace) -> int:
    """Re-estimate, write BAG2 or the CSV, print the final estimate beside the recorded one."""
    from evarobot_lowlevel.errors import ParameterError

    if args.forgetting is not None and not math.isfinite(args.forgetting):
        raise ParameterError(f'--forgetting: {args.forgetting} is not a finite number')
    if wants_table(args, several=True):
        return _many(args)
    src = Path(args.bags[0])
    out = None if args.csv else Path(args.out) if args.out else src.with_name(f'{src.name}_estimate')
    inputs = [src] + ([args.params] if args.params else [])
    output = check_output(args.csv or out, '--csv' if args.csv else '--out', folder=not args.csv,
                          overwrite=args.overwrite, inputs=inputs)  # before any import or read that costs time
    from evarobot_lowlevel.bag.reader import progress_bar
    from evarobot_lowlevel.many_bags.estimate import EstimateOptions, reestimate, recorded_payload_kg
    from evarobot_lowlevel.replay.estimate import recorded_mode, write_csv, write_estimate_bag

    show = not args.no_progress and sys.stderr.isatty()
    options = EstimateOptions(args.estimator, args.forgetting, args.params)
    done = reestimate(src, options, copy=out is not None and not args.estimates_only,
                      bar=progress_bar if show else None)
    bag, scenario, result, checked, check = done.bag, done.scenario, done.result, done.checked, done.check
    origin, unreliable = done.origin, done.unreliable
    print(f'{src}: {result.samples} joint_states, {scenario.estimator.mode} estimator ({origin}), '
          f'{len(result.estimates)} estimates')
    final = result.estimates[-1]
    print(_final('final', final) + f', rejected {final.rejected}' + (' (UNRELIABLE)' if unreliable else ''))
    print(f'  model_mismatch_flagged: {str(check.flagged).lower()}: {check.message}')
    recorded = recorded_payload_kg(bag)
    if recorded is not None:
        print(f'  recorded ({recorded_mode(bag) or "?"}): payload {recorded:.4f} kg (last /diagnostics)')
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


def _many(args: argparse.Namespace) -> int:
    """One row per bag: the final estimate of each (no output bags)."""
    from evarobot_lowlevel.errors import ParameterError
    from evarobot_lowlevel.many_bags.estimate import EstimateOptions
    from evarobot_lowlevel.sim.params import load_scenario

    refuse(args, ('--csv', '--storage', '--estimates-only'))
    scenario = load_scenario(args.params)  # a bad file or value is one error, not one per bag
    if args.forgetting is not None:
        try:
            scenario.with_overrides({'estimator.paper.forgetting_factor': args.forgetting})
        except ParameterError as err:
            raise ParameterError(f'--forgetting: {err}') from None
    options = EstimateOptions(args.estimator, args.forgetting, args.params)
    return run_table('estimate', args, options, [args.params] if args.params else [])
