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
    parser.add_argument('--payload-com-x', type=float, metavar='M', help='payload CoM x in the body frame')
    parser.add_argument('--duration', type=float, metavar='S', help='run length (default 60 s)')
    parser.add_argument('--seed', type=int, metavar='N', help='disturbance seed')
    parser.add_argument('--noise-std', type=float, metavar='NM', help='disturbance std per wheel, 0 = off')
    parser.add_argument('--noise-sample-time', type=float, metavar='S', help='disturbance hold time')
    parser.add_argument('--estimator', choices=('paper', 'robust'), help='estimator mode')
    parser.add_argument('--trajectory', choices=('eight', 'circle', 'line'), help='reference')
    parser.add_argument('--counts-per-rev', type=int, metavar='N',
                        help='encoder counts per wheel turn (44 CPR x 4 x gear 14 = 2464), 0 = ideal')
    parser.add_argument('--velocity-method', choices=('mt', 'difference'), help='driver speed from the counts')
    parser.add_argument('--joint-states-rate', type=float, metavar='HZ', help='joint_states rate (20-1000 Hz)')
    parser.add_argument('--stamp-jitter', type=float, metavar='S', help='joint_states stamp noise std')
    parser.add_argument('--effort', choices=('true', 'false'), help='joint_states carry the effort (false: empty)')
    parser.add_argument('--params', metavar='FILE', help='ROS-style parameter YAML (/**: ros__parameters:)')


def scenario_from_args(args: argparse.Namespace, extra: dict[str, Any] | None = None) -> Scenario:
    """Scenario from --params and the flags; a bad value names its flag and its allowed range."""
    overrides: dict[str, Any] = dict(extra or {})
    for dest, (name, _) in SCENARIO_FLAGS.items():
        value = getattr(args, dest, None)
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
