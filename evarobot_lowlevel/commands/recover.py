"""`evarobot recover BAG`: make a bag readable after its writer was killed."""

from __future__ import annotations

import argparse

from evarobot_lowlevel.commands.paths import nonempty


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG: the bag folder to repair in place."""
    parser.add_argument('bag', type=nonempty, help='rosbag2 folder left by a killed writer (repaired in place), or the bag '
                                    'path of a killed `evarobot sim --bag` (its BAG.partial-<pid> folder is '
                                    'recovered and renamed to BAG), or that .partial-<pid> folder')


def run(args: argparse.Namespace) -> int:
    """Recover and print what was kept, salvaged and dropped."""
    from evarobot_lowlevel.bag.recover import recover

    print('\n'.join(recover(args.bag).lines()))
    return 0
