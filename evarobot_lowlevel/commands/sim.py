"""`evarobot sim`: the whole loop offline at the control period, optionally written to a bag."""

from __future__ import annotations

import argparse
import sys
import time

from evarobot_lowlevel.commands.paths import replacing
from evarobot_lowlevel.commands.common import (add_output_arguments, add_scenario_arguments, add_split_arguments,
                                               check_outputs, check_split, scenario_from_args, write_json)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `evarobot sim`."""
    add_scenario_arguments(parser)
    add_output_arguments(parser)
    add_split_arguments(parser)
    parser.add_argument('--progress', action='store_true',
                        help='print "progress: simulated T s" on stderr after each 0.25 s piece of plant time')


def _progress(t_s: float) -> None:
    """One progress line on stderr (read by bench/bench_crash.py)."""
    sys.stderr.write(f'progress: simulated {t_s:.3f} s\n')
    sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    """Simulate, print the summary, write the bag if asked."""
    scenario = scenario_from_args(args)
    check_split(args)
    outputs = check_outputs(args)
    with replacing(outputs):
        return _run(args, scenario)


def _run(args: argparse.Namespace, scenario) -> int:  # noqa: ANN001 - a Scenario
    from evarobot_lowlevel.first_run import compile_notice
    from evarobot_lowlevel.sim.run import simulate
    from evarobot_lowlevel.model_check.report import run_summary, summary_lines
    from evarobot_lowlevel.sim.summary import format_summary, summarise

    start = time.perf_counter()
    with compile_notice('sim'):  # one line and ticks from an empty cache
        if args.bag:  # simulated and written in pieces of 0.25 s of plant time: a killed run leaves a recoverable bag
            from evarobot_lowlevel.sim.output.stream import write_sim_bag_streaming

            report = _progress if args.progress else None
            log = write_sim_bag_streaming(args.bag, scenario, storage=args.storage, progress=report,
                                          max_duration_s=args.max_bag_duration, max_size_bytes=args.max_bag_size)
        else:
            log = simulate(scenario)
            if args.progress:
                _progress(scenario.sim.duration_s)
    elapsed = time.perf_counter() - start
    summary = summarise(log, scenario.motor.supply_voltage_v)
    summary['wall_time_s'] = elapsed
    summary.update(run_summary(log, scenario))  # the model check (model_check/, outside the kernel sources)
    if summary['reference_warning']:  # slowed down (auto) is a note; a reference left infeasible (off) a warning
        kind = 'note' if summary['reference_time_stretch'] > 1.0 else 'warning'
        print(f"{kind}: {summary['reference_warning']}", file=sys.stderr)
    if args.bag:
        summary['bag'] = args.bag
    if not write_json(args.json, summary):
        print('\n'.join([format_summary(summary), *summary_lines(summary)]))
        print(f'  simulated {summary["duration_s"]:.1f} s in {elapsed:.3f} s' +
              (f'; bag {args.bag}' if args.bag else ''))
    return 0
