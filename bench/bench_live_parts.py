"""Where a live lockstep step's time goes: `evarobot run` under cProfile, its cost split by part.

    .venv/bin/python bench/bench_live_parts.py [--duration 10] [--bag] [--domain N]

Runs `evarobot run --duration D` (one process, its defaults; `--bag`: with the recorder) under cProfile
in a child process and prints, per plant step, the profiled time of each node's every-step callbacks and
of the parts inside them (rclpy's publish and DDS write, decoding, the guards' checks, the estimator's
update and its 50 Hz estimate, the model check, loss counting), and what is left to the executor (its
take, dispatch and waits, in C++). cProfile's overhead is about a microsecond per Python call, so the
parts made of many small calls read high: compare the parts with each other and with an earlier run of
this bench, not with the steps/s of an unprofiled run (bench/bench_graph.py, bench/bench_live_floor.py).
"""

from __future__ import annotations

import argparse
import json
import os
import pstats
import subprocess
import sys
import tempfile
from pathlib import Path

# (label, file suffix, function name): cumulative time of every match; the first five are the callbacks
# the executor calls each step, the rest are parts inside them.
PARTS: tuple[tuple[str, str, str], ...] = (
    ('plant: wheel_voltage_cmd callback', 'nodes/plant_node.py', '_on_cmd'),
    ('controller: joint_states callback', 'nodes/controller_node.py', '_on_joint_states'),
    ('controller: cmd_vel callback', 'nodes/controller_node.py', 'on_raw'),
    ('estimator: joint_states callback', 'nodes/estimator_node.py', '_on_joint_states'),
    ('estimator: wheel_voltage and cmd_vel callbacks', 'nodes/estimator_node.py', '_on_voltage'),
    ('trajectory: joint_states callback', 'nodes/trajectory_node.py', '_on_joint_states'),
    ('recorder: callbacks', 'nodes/recorder_node.py', '_on_message'),
    ('  rclpy publish + DDS write (raw)', '', "<built-in method rclpy._rclpy_pybind11.publish_raw>"),
    ('  rclpy publish + DDS write (message objects)', '', "<built-in method rclpy._rclpy_pybind11.publish>"),
    ('  every-step decoding (nodes/wire.py)', 'nodes/wire.py', 'decode'),
    ('  every-step encoding (nodes/wire.py)', 'nodes/wire.py', 'encode'),
    ("  plant: the command guard's check", 'nodes/command_guard.py', 'check'),
    ('  plant: the core step (numba)', 'model/plant.py', 'step'),
    ('  plant: joint_states, odom, /clock out', 'nodes/plant_node.py', 'publish_step'),
    ('  controller: the PI step (numba)', 'control/controller.py', 'step'),
    ('  estimator: update (numba)', 'estimation/estimator.py', 'update'),
    ('  estimator: estimate and its topics (50 Hz)', 'nodes/estimator_node.py', 'publish'),
    ('  estimator: the model check', 'model_check/live.py', 'add'),
    ('  trajectory: the reference', 'trajectory/__init__.py', 'at'),
    ('  recorder: loss counting by stamps', 'nodes/input_loss.py', 'add'),
    ('  the graph reads (count_publishers)', '', "<built-in method rclpy._rclpy_pybind11.get_count_publishers>"),
)


def parts_per_step(prof: Path, steps: int) -> list[tuple[str, float]]:
    """(label, profiled µs per step) of every part, then the executor's own share and the whole."""
    stats = pstats.Stats(str(prof)).stats  # type: ignore[attr-defined]
    out = []
    spin = 0.0
    for (file, _line, name), (_cc, _nc, tottime, cumtime, _callers) in stats.items():
        if name == '<built-in method rclpy._rclpy_pybind11.spin_until_future_complete>':
            spin += cumtime
    for label, suffix, func in PARTS:
        total = sum(cum for (file, _line, name), (_cc, _nc, _tt, cum, _c) in stats.items()
                    if name == func and (not suffix or file.endswith(suffix)))
        if total:
            out.append((label, 1e6 * total / steps))
    callbacks = sum(v for label, v in out if not label.startswith('  '))
    out.append(('executor: take, dispatch, waits (C++), timers', 1e6 * spin / steps - callbacks))
    out.append(('the whole step (spin)', 1e6 * spin / steps))
    return out


def main() -> int:
    """Profile one run and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='plant time (s)')
    parser.add_argument('--bag', action='store_true', help='with the recorder')
    parser.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID') or os.getpid() % 101 + 1))
    opts = parser.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(opts.domain))
    with tempfile.TemporaryDirectory() as tmp:
        prof, summary = Path(tmp) / 'run.prof', Path(tmp) / 'run.json'
        cmd = [sys.executable, '-m', 'cProfile', '-o', str(prof), '-m', 'evarobot_lowlevel', 'run', '--quiet',
               '--duration', f'{opts.duration:g}', '--json', str(summary)]
        if opts.bag:
            cmd += ['--bag', f'{tmp}/bag']
        subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
        result = json.loads(summary.read_text())
        steps = int(result['robots'][0]['steps'])
        rows = parts_per_step(prof, steps)
    print(f'evarobot run under cProfile, {steps} steps{" with the recorder" if opts.bag else ""}: '
          f'{result["steps_per_s"]:.0f} steps/s profiled; load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    print('| part | profiled µs per step |\n|---|---|')
    for label, value in rows:
        print(f'| {label.strip() if not label.startswith("  ") else "… " + label.strip()} | {value:.1f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
