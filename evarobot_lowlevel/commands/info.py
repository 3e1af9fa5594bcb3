"""`evarobot info BAG`: topics, types, counts, rates, duration and storage of a bag."""

from __future__ import annotations

import argparse

from evarobot_lowlevel.commands.paths import nonempty


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG: a rosbag2 folder or a single .mcap/.db3 file."""
    parser.add_argument('bag', type=nonempty, help='rosbag2 folder (or a single .mcap / .db3 file)')


def run(args: argparse.Namespace) -> int:
    """Print the summary; a bad bag raises BagError (one line, exit 2)."""
    from evarobot_lowlevel.bag.info import format_summary, summarize

    print(format_summary(summarize(args.bag)))
    return 0
