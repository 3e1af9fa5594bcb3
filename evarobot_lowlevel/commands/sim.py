"""`evarobot sim`: the whole loop offline at the control period, optionally written to a bag."""

from __future__ import annotations

import argparse
import sys
import time

from evarobot_lowlevel.commands.common import (add_output_arguments, add_scenario_arguments, check_outputs,
                                               scenario_from_args, write_json)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `evarobot sim`."""
    add_scenario_arguments(parser)
    add_output_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Simulate, print the summary, write the bag if asked."""
    from evarobot_lowlevel.sim.run import simulate
    from evarobot_lowlevel.sim.summary import format_summary, summarise

    scenario = scenario_from_args(args)
    check_outputs(args)
    start = time.perf_counter()
    log = simulate(scenario)
    elapsed = time.perf_counter() - start
    summary = summarise(log, scenario.motor.supply_voltage_v)
    summary['wall_time_s'] = elapsed
    if summary['reference_warning']:  # slowed down (auto) is a note; a reference left infeasible (off) a warning
        kind = 'note' if summary['reference_time_stretch'] > 1.0 else 'warning'
        print(f"{kind}: {summary['reference_warning']}", file=sys.stderr)
    if args.bag:
        from evarobot_lowlevel.bag.writer import write_sim_bag

        write_sim_bag(args.bag, log, storage=args.storage)
        summary['bag'] = args.bag
    if not write_json(args.json, summary):
        print(format_summary(summary))
        print(f'  simulated {summary["duration_s"]:.1f} s in {elapsed:.3f} s' +
              (f'; bag {args.bag}' if args.bag else ''))
    return 0
