"""The `evarobot` command line.

Each subcommand lives in `commands/<name>.py` and is imported lazily, so `evarobot sim` and the bag tools
never import rclpy.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from evarobot_lowlevel.errors import EvarobotError
from evarobot_lowlevel.interrupts import follow_parent, forget_handled_interrupt

DESCRIPTION = ('evarobot simulates, runs (as a live ROS 2 graph) and analyses a differential-drive robot '
               'whose controller estimates its payload online, and records and replays its rosbag2 bags.')

# name -> one-line help; the module evarobot_lowlevel.commands.<name> implements it.
COMMANDS = {
    'sim': 'offline simulation of the paper scenario (no ROS needed)',
    'demo': "the paper's two cases (0 kg, 10 kg): bags, figures and metrics",
    'run': 'the live ROS 2 graph (plant, controller, estimator, trajectory, recorder)',
    'info': 'topics, types, counts, rates and duration of a bag',
    'analyze': 'metrics.json and figures from one or more bags, or one row per bag (--table) on Dask',
    'estimate': 'run an estimator over a recorded bag, or over many bags: one row per bag on Dask',
    'play': 'republish a bag onto live ROS 2 topics',
    'recover': 'make a bag readable after its writer was killed',
    'calibrate': 'the model (motors, friction, wheel radii and separation) from bags of the robot with a known payload',
    'study': 'a Monte Carlo study file (cases x payloads x seeds) as Dask tasks: Parquet and summary tables',
}


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print `evarobot: error: ...` and exit 2."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def load_command(name: str) -> object | None:
    """The module of subcommand `name` (commands/<name>.py), None where this install lacks it."""
    try:
        return importlib.import_module(f'evarobot_lowlevel.commands.{name}')
    except ModuleNotFoundError as err:
        if err.name != f'evarobot_lowlevel.commands.{name}':
            raise
        return None


def build_parser(selected: str | None = None) -> argparse.ArgumentParser:
    """Parser with every subcommand this install has, with the arguments of `selected` (None: of every one).

    Only the selected command's module is imported: `evarobot info` or `evarobot --help` (`selected` no
    command) do not import what `sim` needs (numba: about half a second of a process start).
    """
    parser = _Parser(prog='evarobot', description=DESCRIPTION)
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    for name, text in COMMANDS.items():
        if selected is None or name == selected:
            module = load_command(name)
            if module is None:
                continue
            cmd = sub.add_parser(name, help=text, description=text)
            module.add_arguments(cmd)  # type: ignore[attr-defined]
            cmd.set_defaults(_module=module)
        elif importlib.util.find_spec(f'evarobot_lowlevel.commands.{name}') is not None:
            sub.add_parser(name, help=text, description=text)  # listed; never parsed in this process
    return parser


def _selected(argv: Sequence[str] | None) -> str:
    """The subcommand named on the command line ('' when none is: `evarobot --help`)."""
    words = sys.argv[1:] if argv is None else argv
    return next((w for w in words if not w.startswith('-')), '')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, run, turn our errors into one line on stderr and exit code 2."""
    follow_parent()  # a live case of `evarobot demo` ends with the demo
    try:
        return _main(argv)
    finally:  # Ctrl-C handled anywhere below (here, or in `run`) ends with our exit code, not SIGINT
        forget_handled_interrupt()


def _main(argv: Sequence[str] | None) -> int:
    """`main` without the interrupt bookkeeping."""
    try:
        args = build_parser(_selected(argv)).parse_args(argv)
    except KeyboardInterrupt:  # Ctrl-C while the subcommands are being imported
        print('evarobot: interrupted', file=sys.stderr)
        return 130
    try:
        return int(args._module.run(args) or 0)
    except EvarobotError as err:
        print(f'evarobot {args.command}: error: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'evarobot {args.command}: interrupted', file=sys.stderr)
        return 130

if __name__ == '__main__':
    sys.exit(main())
