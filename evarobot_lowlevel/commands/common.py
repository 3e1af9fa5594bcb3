"""Flags shared by `evarobot sim`, `run` and `demo`, mapped onto dotted parameter names."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import yaml

from evarobot_lowlevel.commands.paths import Output, check_output, nonempty, write_text_atomic
from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.sim.params import Scenario, load_scenario

NO_TRAJECTORY = 'none'
CALIBRATION_TRAJECTORY = 'calibrate'  # --trajectory calibrate: the calibration eight (docs/calibration.md)
# Four 15 s eights of 1.5 m amplitude (inside 3 m x 3 m): both turns, a wide range of wheel speeds and four
# times the paper eight's acceleration, what `evarobot calibrate` needs; --set changes either value.
CALIBRATION_EIGHT = {'trajectory.amplitude_m': 1.5, 'trajectory.period_s': 15.0}

# flag dest -> (dotted parameter, flag spelling)
SCENARIO_FLAGS = {
    'payload': ('payload.mass_kg', '--payload'),
    'payload_com_x': ('payload.com_x_m', '--payload-com-x'),
    'payload_change': ('payload.changes', '--payload-change'),  # repeated: joined with ','
    'duration': ('sim.duration_s', '--duration'),
    'seed': ('disturbance.seed', '--seed'),
    'noise_std': ('disturbance.std_nm', '--noise-std'),
    'noise_sample_time': ('disturbance.sample_time_s', '--noise-sample-time'),
    'estimator': ('estimator.mode', '--estimator'),
    'trajectory': ('trajectory.kind', '--trajectory'),
    'counts_per_rev': ('encoder.counts_per_rev', '--counts-per-rev'),
    'velocity_method': ('encoder.velocity_method', '--velocity-method'),
    'joint_states_rate': ('joint_states.rate_hz', '--joint-states-rate'),
    'stamp_jitter': ('joint_states.stamp_jitter_s', '--stamp-jitter'),
    'effort': ('joint_states.effort', '--effort'),
}


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """The scenario flags (defaults come from the YAML / dataclasses, not from here)."""
    parser.add_argument('--payload', type=float, metavar='KG', help='payload mass (0-50 kg)')
    parser.add_argument('--payload-change', action='append', metavar='T:KG',
                        help='at plant time T s the payload becomes KG kg (repeatable)')
    parser.add_argument('--payload-com-x', type=float, metavar='M', help='payload CoM x in the body frame')
    parser.add_argument('--duration', type=float, metavar='S', help='run length (default 60 s)')
    parser.add_argument('--seed', type=int, metavar='N', help='disturbance seed')
    parser.add_argument('--noise-std', type=float, metavar='NM', help='disturbance std per wheel, 0 = off')
    parser.add_argument('--noise-sample-time', type=float, metavar='S', help='disturbance hold time')
    parser.add_argument('--estimator', choices=('paper', 'robust'), help='estimator mode')
    parser.add_argument('--trajectory', choices=('eight', 'circle', 'line', CALIBRATION_TRAJECTORY, NO_TRAJECTORY),
                        help='reference; calibrate: the calibration eight for `evarobot calibrate` (1.5 m, 15 s); '
                        'none: start at rest and follow cmd_vel from outside (run: no trajectory node)')
    parser.add_argument('--counts-per-rev', type=int, metavar='N',
                        help='encoder counts per wheel turn (44 CPR x 4 x gear 14 = 2464), 0 = ideal')
    parser.add_argument('--velocity-method', choices=('mt', 'difference'), help='driver speed from the counts')
    parser.add_argument('--joint-states-rate', type=float, metavar='HZ', help='joint_states rate (20-1000 Hz)')
    parser.add_argument('--stamp-jitter', type=float, metavar='S', help='joint_states stamp noise std')
    parser.add_argument('--effort', choices=('true', 'false'), help='joint_states carry the effort (false: empty)')
    parser.add_argument('--params', metavar='FILE', help='ROS-style parameter YAML (/**: ros__parameters:)')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='any core parameter, e.g. --set payload.com_x_m=-0.1 (repeatable; after --params)')


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """--bag, --storage and --json [FILE] (the same in `sim` and `run`)."""
    parser.add_argument('--bag', metavar='DIR', type=nonempty, help='write a rosbag2 bag into this new folder (must not exist)')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='bag storage')
    parser.add_argument('--json', metavar='FILE', nargs='?', const='-', type=nonempty,
                        help='the summary as JSON: into FILE, or on stdout (instead of the text) without FILE')
    parser.add_argument('--overwrite', action='store_true', help='replace a --bag folder or --json file an earlier evarobot command wrote (never anything else)')


MIN_SPLIT_S = 1.0  # --max-bag-duration: 0 (no split) or at least this much bag time per storage file
MIN_SPLIT_BYTES = 86016  # --max-bag-size: 0 (no split) or at least this (rosbag2's minimum)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: not a number') from None
    if not (value == 0.0 or MIN_SPLIT_S <= value <= 1e9):  # also rejects NaN
        raise argparse.ArgumentTypeError(f'{text}: must be 0 (no split) or in [{MIN_SPLIT_S:g}, 1e9] s')
    return value


def _bytes(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text}: not a whole number of bytes') from None
    if not (value == 0 or MIN_SPLIT_BYTES <= value <= 2**62):
        raise argparse.ArgumentTypeError(f'{text}: must be 0 (no split) or in [{MIN_SPLIT_BYTES}, 2^62] bytes')
    return value


def add_split_arguments(parser: argparse.ArgumentParser) -> None:
    """--max-bag-duration and --max-bag-size (rosbag2's splitting; default: one storage file per bag)."""
    parser.add_argument('--max-bag-duration', type=_seconds, default=0.0, metavar='S',
                        help='mcap: start a new storage file after S s of bag time (0 = one file, the default)')
    parser.add_argument('--max-bag-size', type=_bytes, default=0, metavar='BYTES',
                        help='mcap: start a new storage file once one reaches BYTES (0 = no limit, the default)')


def check_split(args: argparse.Namespace) -> None:
    """Splitting needs mcap storage (rosbags writes one sqlite3 file)."""
    if (args.max_bag_duration or args.max_bag_size) and args.storage != 'mcap':
        raise ParameterError('--max-bag-duration/--max-bag-size: only with --storage mcap')


def check_outputs(args: argparse.Namespace) -> list[Output]:
    """Before the run: --bag and --json FILE must be new (or an earlier evarobot output, with --overwrite) in a
    writable folder, and neither may be, hold or lie in the --params file, a bag, or each other."""
    inputs = [args.params] if getattr(args, 'params', None) else []
    outputs: list[Output] = []
    if getattr(args, 'bag', None):
        outputs.append(check_output(args.bag, '--bag', overwrite=args.overwrite, folder=True, inputs=inputs))
    if getattr(args, 'json', None) not in (None, '-'):
        outputs.append(check_output(args.json, '--json', overwrite=args.overwrite, folder=False, inputs=inputs,
                                    others=outputs))
    return outputs


def write_json(target: str | None, summary: dict[str, Any]) -> bool:
    """Write the summary for --json (stdout for '-'); True when it went to stdout (no text summary then)."""
    if target is None:
        return False
    text = json.dumps(summary, indent=2)
    if target == '-':
        sys.stdout.write(text + '\n')
        return True
    write_text_atomic(target, text + '\n')
    return False


def set_overrides(items: list[str]) -> dict[str, Any]:
    """--set NAME=VALUE items as {dotted name: YAML value}; a malformed item raises ParameterError."""
    overrides: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition('=')
        if not sep or not name.strip():
            raise ParameterError(f'--set {item!r}: expected NAME=VALUE')
        try:
            overrides[name.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ParameterError(f'--set {item!r}: the value is not a YAML scalar') from None
    return overrides


def no_trajectory(args: argparse.Namespace) -> bool:
    """--trajectory none: no reference (the robot starts at rest and follows outside commands)."""
    return getattr(args, 'trajectory', None) == NO_TRAJECTORY


def scenario_from_args(args: argparse.Namespace, extra: dict[str, Any] | None = None) -> Scenario:
    """Scenario from --params, --set and the flags; a bad value names its flag and its allowed range.

    --trajectory none is a line at 0 m/s: the robot starts at rest where the line starts; --trajectory
    calibrate is the eight of CALIBRATION_EIGHT.
    """
    overrides: dict[str, Any] = set_overrides(getattr(args, 'set', None) or [])
    overrides.update(extra or {})
    for dest, (name, flag) in SCENARIO_FLAGS.items():
        value = getattr(args, dest, None)
        if isinstance(value, list):
            value = ','.join(str(v) for v in value)
        if value is not None:
            if name in overrides:
                raise ParameterError(f'{flag} and --set {name}: both given; give one of them')
            overrides[name] = value
    if no_trajectory(args):
        overrides.update({'trajectory.kind': 'line', 'trajectory.speed_mps': 0.0})
    if getattr(args, 'trajectory', None) == CALIBRATION_TRAJECTORY:
        overrides['trajectory.kind'] = 'eight'
        for name, value in CALIBRATION_EIGHT.items():
            overrides.setdefault(name, value)
    base = load_scenario(args.params) if getattr(args, 'params', None) else Scenario()
    try:
        scenario = base.with_overrides(overrides)
    except ParameterError as err:
        for dest, (name, flag) in SCENARIO_FLAGS.items():
            if str(err).startswith(f'{name} ') and getattr(args, dest, None) is not None:
                raise ParameterError(f'{flag}: {err}') from None
        raise
    check_changes(scenario, '--payload-change' if getattr(args, 'payload_change', None) else 'payload.changes')
    return scenario


def check_changes(scenario: Scenario, flag: str) -> None:
    """A payload change after the end of the run is an error (it would never happen)."""
    from evarobot_lowlevel.model.params import payload_changes

    duration_s = scenario.sim.duration_s
    for t_s, kg in payload_changes(scenario.payload.changes):
        if t_s > duration_s:
            raise ParameterError(f'{flag} {t_s:g}:{kg:g}: at {t_s:g} s, after the end of the run ({duration_s:g} s)')
