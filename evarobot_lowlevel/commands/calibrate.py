"""`evarobot calibrate BAG... --out calibrated.yaml [--reference-topic T] [--figure PNG]`: the model from bags.

Bags of the robot with a known payload (the empty robot by default): per wheel R_a, K_b, L_a, the torque
scale, viscous and Coulomb friction, and with a pose reference the wheel radii and separation
(docs/calibration.md). The output is a params file `--params` loads; the report goes to stdout.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

from evarobot_lowlevel.commands.paths import (Output, add_overwrite, check_output, nonempty, replacing,
                                              write_text_atomic)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG..., --out, --reference-topic, --figure, the model (--params, --payload)."""
    parser.add_argument('bags', nargs='+', metavar='BAG', type=nonempty,
                        help='rosbag2 folders (or .mcap / .db3 files) with /joint_states and /wheel_voltage')
    parser.add_argument('--out', metavar='FILE', type=nonempty, required=True,
                        help='the calibrated params file (YAML for --params / --params-file; must not exist)')
    parser.add_argument('--reference-topic', metavar='TOPIC',
                        help='external pose reference (nav_msgs/Odometry or geometry_msgs/PoseStamped of the axle '
                        'centre, e.g. /ground_truth): fits the wheel radii and separation')
    parser.add_argument('--figure', metavar='PNG', type=nonempty, help='write the residuals before and after as PNG')
    parser.add_argument('--params', metavar='FILE', type=nonempty,
                        help='the model the bags were recorded with (default: config defaults)')
    parser.add_argument('--payload', type=float, metavar='KG', default=0.0,
                        help='the known payload during the bags (default 0: the empty robot)')
    add_overwrite(parser)


def _figure_ours(path: Path) -> bool:
    """A PNG this command wrote (--overwrite replaces only that)."""
    from evarobot_lowlevel.calibration.figure import SOFTWARE

    try:
        with open(path, 'rb') as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return head.startswith(b'\x89PNG\r\n\x1a\n') and SOFTWARE.encode() in head


def _check(path: str, flag: str, overwrite: bool, inputs: list[str], others: list[Output],
           ours: Callable[[Path], bool]) -> Output:
    """check_output, with --overwrite also for a file of ours that check_output does not recognise."""
    p = Path(path)
    mine = overwrite and p.is_file() and not p.is_symlink() and ours(p)
    if mine:  # the checks of a new file beside it, and that it is neither an input nor another output
        from evarobot_lowlevel.errors import EvarobotError

        for other, what in [(inp, f'the input {inp}') for inp in inputs] + [(o.path, f'the {o.flag} output')
                                                                          for o in others]:
            if os.path.realpath(other) == os.path.realpath(p):
                raise EvarobotError(f'{flag} {p}: is {what}; choose another path')
        out = check_output(p.with_name(f'.{p.name}.probe-new'), flag, folder=False, overwrite=False,
                           inputs=inputs, others=others)
        out.path, out.replaces = p, True
        return out
    return check_output(p, flag, folder=False, overwrite=overwrite, inputs=inputs, others=others)


def _params_ours(path: Path) -> bool:
    from evarobot_lowlevel.calibration.output import HEADER

    try:
        with open(path, 'rb') as fh:
            return fh.read(len(HEADER)) == HEADER.encode()
    except OSError:
        return False


def run(args: argparse.Namespace) -> int:
    """Check the paths, calibrate, write the params file (and figure), print the report."""
    from evarobot_lowlevel.errors import ParameterError

    if not (math.isfinite(args.payload) and 0.0 <= args.payload <= 50.0):
        raise ParameterError(f'--payload: {args.payload} is invalid: must be a finite number in [0, 50] kg')
    inputs = list(args.bags) + ([args.params] if args.params else [])
    outputs = [_check(args.out, '--out', args.overwrite, inputs, [], _params_ours)]
    if args.figure:
        outputs.append(_check(args.figure, '--figure', args.overwrite, inputs, outputs, _figure_ours))
    from evarobot_lowlevel.bag.reader import require_bag

    for bag in args.bags:
        require_bag(Path(bag))
    import numpy as np

    from evarobot_lowlevel.calibration.fit import calibrate_bags
    from evarobot_lowlevel.calibration.output import params_yaml, report_text
    from evarobot_lowlevel.sim.params import load_scenario

    scenario = load_scenario(args.params, {'payload.mass_kg': args.payload})
    try:
        cal = calibrate_bags(args.bags, scenario, args.reference_topic)
    except np.linalg.LinAlgError:
        raise ParameterError('cannot calibrate: the bags do not identify the parameters (singular equations): '
                             'drive more, e.g. --trajectory calibrate') from None
    except ValueError as err:
        raise ParameterError(f'cannot calibrate: {err}') from None
    text = params_yaml(cal)
    _check_loads(text)
    with replacing(outputs):
        write_text_atomic(args.out, text)
        if args.figure:
            from evarobot_lowlevel.calibration.figure import residual_figure

            residual_figure(cal, args.figure)
    print(report_text(cal))
    print(f'  wrote {args.out}' + (f' and {args.figure}' if args.figure else ''))
    return 0


def _check_loads(text: str) -> None:
    """The params file must load as --params loads it (ranges included); else one line, nothing written."""
    import yaml

    from evarobot_lowlevel.errors import ParameterError
    from evarobot_lowlevel.parameters import flatten
    from evarobot_lowlevel.sim.params import Scenario

    tree = yaml.safe_load(text)
    flat = flatten(tree['/**']['ros__parameters'] or {})
    try:
        Scenario().with_overrides(flat)
    except ParameterError as err:
        raise ParameterError(f'the calibrated values are outside the model\'s ranges ({err}); not written') from None
