"""`evarobot analyze BAG... [--out DIR]`: metrics.json and PNG figures from one or more bags."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG... and --out."""
    parser.add_argument('bags', nargs='+', metavar='BAG', help='rosbag2 folders (or .mcap / .db3 files)')
    parser.add_argument('--out', type=Path, default=None,
                        help='output folder (default: <first bag>_analysis next to it)')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')


def run(args: argparse.Namespace) -> int:
    """Analyze, write the outputs and print a summary."""
    from evarobot_lowlevel.bag.analysis import analyze_bags, print_summary

    first = Path(args.bags[0])
    out = args.out or first.with_name(f'{first.name}_analysis')
    progress = not args.no_progress and sys.stderr.isatty()
    summary = analyze_bags(args.bags, out, progress=progress)
    print_summary(summary, out)
    return 0
