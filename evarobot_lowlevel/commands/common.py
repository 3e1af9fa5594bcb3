"""Flags shared by `evarobot sim`, `run` and `demo`, mapped onto dotted parameter names."""

from __future__ import annotations

import argparse
from typing import Any

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.sim.params import Scenario, load_scenario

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
    parser.add_argument('--trajectory', choices=('eight', 'circle', 'line'), help='reference')
    parser.add_argument('--params', metavar='FILE', help='ROS-style parameter YAML (/**: ros__parameters:)')


def scenario_from_args(args: argparse.Namespace, extra: dict[str, Any] | None = None) -> Scenario:
    """Scenario from --params and the flags; a bad value names its flag and its allowed range."""
    overrides: dict[str, Any] = dict(extra or {})
    for dest, (name, _) in SCENARIO_FLAGS.items():
        value = getattr(args, dest, None)
        if isinstance(value, list):
            value = ','.join(str(v) for v in value)
        if value is not None:
            overrides[name] = value
    base = load_scenario(args.params) if getattr(args, 'params', None) else Scenario()
    try:
        return base.with_overrides(overrides)
    except ParameterError as err:
        for dest, (name, flag) in SCENARIO_FLAGS.items():
            if str(err).startswith(f'{name} ') and getattr(args, dest, None) is not None:
                raise ParameterError(f'{flag}: {err}') from None
        raise
