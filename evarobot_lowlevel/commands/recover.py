"""`evarobot recover BAG`: make a bag readable after its writer was killed."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG: the bag folder to repair in place."""
    parser.add_argument('bag', help='rosbag2 folder left by a killed writer (repaired in place)')


def run(args: argparse.Namespace) -> int:
    """Recover and print what was kept, salvaged and dropped."""
    from evarobot_lowlevel.bag.recover import recover_bag

    print('\n'.join(recover_bag(args.bag).lines()))
    return 0
