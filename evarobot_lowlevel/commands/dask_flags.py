"""--scheduler and --workers, shared by `evarobot study` and the many-bags tables of `analyze` and `estimate`."""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable

from evarobot_lowlevel.errors import ParameterError

_ADDRESS = re.compile(r'(tcp|tls|inproc|ucx|ws|wss)://\S+')


def whole_number(low: int, high: int = 4096) -> Callable[[str], int]:
    """argparse type: a whole number in [low, high]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text}: not a whole number') from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f'{text}: must be in [{low}, {high}]')
        return value

    return parse


def add_dask_arguments(parser: argparse.ArgumentParser, *, workers_low: int = 1, workers_help: str = '') -> None:
    """The --scheduler and --workers flags."""
    parser.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                        help='an existing Dask scheduler (default: an embedded LocalCluster on this machine)')
    parser.add_argument('--workers', type=whole_number(workers_low), metavar='N',
                        help=workers_help or 'worker processes of the embedded LocalCluster (default: one per core)')


def check_dask_arguments(args: argparse.Namespace) -> None:
    """ParameterError (one line) for --workers with --scheduler, or a scheduler that is not an address."""
    if args.scheduler and args.workers is not None:
        raise ParameterError('--workers is for the embedded cluster: not with --scheduler')
    if args.scheduler and not _ADDRESS.fullmatch(args.scheduler):
        raise ParameterError(f'--scheduler {args.scheduler!r}: expected an address such as tcp://HOST:PORT')
