"""What both ways of `evarobot run` share: the node names, each node's parameters, bag folders, tracking, the summary.

`commands/run.py` (one process) and `commands/run_separate.py` (one process per node) both import this
module; neither imports the other at module level.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from evarobot_lowlevel.commands.common import no_trajectory
from evarobot_lowlevel.sim.params import Scenario

NODE_NAMES = ('plant', 'controller', 'estimator', 'trajectory', 'recorder')
ESTIMATE_WAIT_S = 10.0  # after the plants finished, wall time to wait for the estimators' last estimates (a sample
# whose cmd_vel never comes waits estimator reference_wait_s, 4 s)


def wants_trajectory(args: argparse.Namespace) -> bool:
    """False for --trajectory none (no trajectory node)."""
    return not no_trajectory(args)


def node_parameters(scenario: Scenario, args: argparse.Namespace, bag: str | None) -> dict[str, dict[str, Any]]:
    """Parameters of each node (the scenario's values plus each node's own)."""
    import json

    from evarobot_lowlevel.bag.metadata import scenario_custom_data

    flat = scenario.to_flat()
    sim_time = args.mode != 'async'
    common = {**flat, 'use_sim_time': sim_time}
    out = {name: dict(common) for name in NODE_NAMES}
    out['plant'].update(mode=args.mode, real_time_factor=float(args.real_time_factor))
    # Paired with the trajectory's cmd_vel by stamp in sim time; with no trajectory, the newest command.
    out['controller'].update(sync_cmd_vel=sim_time and wants_trajectory(args))
    if not wants_trajectory(args):  # outside commands are not published ahead: use each sample at once
        out['estimator'].update(reference_wait_s=0.0)
    out['recorder'] = {'use_sim_time': sim_time, 'bag_path': bag or '', 'storage': args.storage,
                       'custom_data': json.dumps(scenario_custom_data(scenario)),
                       'max_bag_duration_s': float(getattr(args, 'max_bag_duration', 0.0)),
                       'max_bag_size_bytes': int(getattr(args, 'max_bag_size', 0))}
    return out


def bag_folder(namespace: str) -> str:
    """The bag subfolder of a robot when there are several: its namespace (robot1, a_b for a/b; root)."""
    return namespace.strip('/').replace('/', '_') or 'root'


def bag_of(args: argparse.Namespace, namespaces: list[str], i: int) -> str | None:
    """The bag folder of robot i (a subfolder named after its namespace when there are several)."""
    if not args.bag:
        return None
    if len(namespaces) == 1:
        return args.bag
    Path(args.bag).mkdir(exist_ok=True)
    return str(Path(args.bag) / bag_folder(namespaces[i]))


class Tracker:
    """Position error of the plant against the reference at every step (the summary's tracking RMS)."""

    def __init__(self, scenario: Scenario) -> None:
        """Reference of the scenario's trajectory (time-scaled as the trajectory node scales it)."""
        from evarobot_lowlevel.trajectory.scaling import scaled_trajectory

        self.trajectory = scaled_trajectory(scenario)[0]
        self.period_s = scenario.sim.control_period_s
        self.sumsq, self.count, self.max_m = 0.0, 0, 0.0

    def __call__(self, step: int, state) -> None:
        """Add the error of step `step` (state: x, y, ...)."""
        x, y, _, _, _ = self.trajectory.at(step * self.period_s)
        err2 = (state[0] - x) ** 2 + (state[1] - y) ** 2
        self.sumsq += err2
        self.count += 1
        self.max_m = max(self.max_m, math.sqrt(err2))

    @property
    def rms_m(self) -> float:
        """RMS position error so far (NaN before the first step)."""
        return math.sqrt(self.sumsq / self.count) if self.count else math.nan


def run_result(scenario: Scenario, args: argparse.Namespace, robots: list[dict[str, Any]], interrupted: bool,
            stepping_s: float, total_s: float, how: str) -> dict[str, Any]:
    """The run's summary: wall times, speed, the real-time factor achieved, and each robot's numbers."""
    steps = sum(r.get('steps', 0) for r in robots)
    plant_s = max((r.get('plant_time_s', 0.0) for r in robots), default=0.0)
    return {
        'mode': args.mode, 'processes': how, 'interrupted': interrupted, 'stepping_wall_s': stepping_s,
        'total_wall_s': total_s, 'steps_per_s': steps / stepping_s if stepping_s > 0 else math.nan,
        'real_time_factor': float(args.real_time_factor) if args.mode == 'realtime' else None,
        'achieved_real_time_factor': plant_s / stepping_s if stepping_s > 0 else math.nan,
        'trajectory': 'none' if not wants_trajectory(args) else scenario.trajectory.kind,
        'duration_s': scenario.sim.duration_s, 'robots': robots,
    }
