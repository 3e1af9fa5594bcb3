"""Bench: the graph started by its executables (plant, controller, estimator, trajectory) against `evarobot run`.

    .venv/bin/python bench/bench_executables.py [--duration 30] [--env K=V] [-p NAME:=VALUE] [--skip realtime] [--repeats 3]

Each node is started by its console script (from the interpreter's bin folder; `python -m
evarobot_lowlevel.nodes NAME` where there is none) with the shipped parameter file and use_sim_time,
as docs/conventions.md ("Starting nodes without ros2cli") shows, and nothing else but the plant's mode,
duration, `at_end:=exit` and `wait_for_subscribers:=3`: the nodes' own defaults. The plant's
"scenario finished" line gives the real-time factor achieved (plant time over the wall time of its
steps). Beside it, in the same run: `evarobot run --mode realtime` of the same length, and lockstep
against `evarobot run --processes separate`. Targets (issue 33): realtime within 2 % of `evarobot run`
when that holds real time; lockstep within 20 % of `--processes separate`. `--env` and `-p` add
environment variables and plant parameters to the executables' runs (to find what a default costs).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench_graph import _load, run

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from dds_domains import free_domain  # noqa: E402 - the test helpers' domain locks

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'evarobot.yaml'
NODES = ('controller_node', 'estimator_node', 'trajectory_node')
FINISHED = re.compile(r'scenario finished: (\d+) steps, .* (\d+) command timeouts, achieved real-time factor '
                      r'([0-9.einfa]+)')
CONTROL_PERIOD_S = 0.001  # sim.control_period_s of the shipped parameter file


def _command(name: str) -> list[str]:
    """The node's console script beside this interpreter, else `python -m evarobot_lowlevel.nodes NAME`."""
    script = Path(sys.executable).parent / name
    if script.exists() or shutil.which(name):
        return [str(script) if script.exists() else name]
    return [sys.executable, '-m', 'evarobot_lowlevel.nodes', name]


def run_executables(mode: str, duration_s: float, domain: int, env_extra: dict[str, str],
                    plant_extra: list[str]) -> tuple[int, int, float]:
    """Start the four nodes by their executables; (steps, command timeouts, achieved real-time factor) from the
    plant's end line."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain), **env_extra)
    common = ['--ros-args', '--params-file', str(CONFIG), '-p', 'use_sim_time:=true']
    others = [subprocess.Popen([*_command(n), *common], env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL) for n in NODES]
    plant_args = ['-p', f'mode:={mode}', '-p', f'sim.duration_s:={duration_s:.1f}', '-p', 'at_end:=exit',
                  '-p', 'wait_for_subscribers:=3']
    for extra in plant_extra:
        plant_args += ['-p', extra]
    try:
        plant = subprocess.run([*_command('plant_node'), *common, *plant_args], env=env, capture_output=True,
                               text=True, timeout=duration_s * 100 + 300)
    finally:
        for p in others:
            p.send_signal(signal.SIGINT)
        for p in others:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
    found = FINISHED.search(plant.stderr + plant.stdout)
    if plant.returncode != 0 or found is None:
        raise SystemExit(f'plant_node exit {plant.returncode}: {(plant.stderr or plant.stdout).strip()[-800:]}')
    return int(found.group(1)), int(found.group(2)), float(found.group(3))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=30.0, help='plant time of every run (s)')
    parser.add_argument('--domain', type=int, help='DDS domain of every run (default: a free one each, '
                        'test/dds_domains.py: another graph on the domain would spoil the figures)')
    parser.add_argument('--env', action='append', default=[], metavar='K=V', help='environment of the executables')
    parser.add_argument('-p', dest='plant', action='append', default=[], metavar='NAME:=VALUE',
                        help='a further plant parameter of the executables')
    parser.add_argument('--skip', choices=('realtime', 'lockstep'), help='leave one part out')
    parser.add_argument('--repeats', type=int, default=1, help='alternated rounds (the median ratio is reported)')
    opts = parser.parse_args()
    env_extra = dict(item.split('=', 1) for item in opts.env)

    def domain() -> int:
        return opts.domain or free_domain(keep=True)

    dur = f'{opts.duration:g}'
    print(f'load average before: {_load()}; {opts.duration:g} s of plant time per run; executables: '
          f'{" ".join(_command("plant_node"))} ...; extra: {opts.env or "-"} {opts.plant or ""}')
    ratios: dict[str, list[float]] = {'realtime': [], 'lockstep': []}
    for i in range(opts.repeats):
        if opts.skip != 'realtime':
            t0 = time.monotonic()
            steps, timeouts, exe_rtf = run_executables('realtime', opts.duration, domain(), env_extra, opts.plant)
            exe_wall = time.monotonic() - t0
            res = run(['--mode', 'realtime', '--duration', dur], domain())
            run_rtf = res['achieved_real_time_factor']
            ratios['realtime'].append(exe_rtf / run_rtf)
            print(f'realtime (real_time_factor 1.0), round {i + 1}')
            print(f'  executables            real-time factor {exe_rtf:.4f}  ({steps} steps, {timeouts} command '
                  f'timeouts, {exe_wall:.0f} s wall from the first start)')
            print(f'  evarobot run           real-time factor {run_rtf:.4f}  (late steps '
                  f'{res["robots"][0]["late_steps"]})')
            print(f'  ratio {exe_rtf / run_rtf:.4f}' + ('' if run_rtf >= 0.98 else
                                                       ' (evarobot run did not hold real time)'), flush=True)
        if opts.skip != 'lockstep':
            steps, timeouts, exe_rtf = run_executables('lockstep', opts.duration, domain(), env_extra, opts.plant)
            exe_sps = exe_rtf / CONTROL_PERIOD_S
            res = run(['--processes', 'separate', '--duration', dur], domain())
            sep_sps = res['steps_per_s']
            ratios['lockstep'].append(exe_sps / sep_sps)
            print(f'lockstep, round {i + 1}')
            print(f'  executables                       {exe_sps:7.0f} steps/s  ({steps} steps, {timeouts} command '
                  'timeouts)')
            print(f'  evarobot run --processes separate {sep_sps:7.0f} steps/s  ({res["robots"][0]["timeouts"]} '
                  'command timeouts)')
            print(f'  ratio {exe_sps / sep_sps:.3f}', flush=True)
    for part, bound in (('realtime', 0.02), ('lockstep', 0.20)):
        if ratios[part]:
            mid = statistics.median(ratios[part])
            print(f'{part}: median ratio {mid:.3f} of {len(ratios[part])}; target within {bound:.0%} '
                  f'{"met" if mid >= 1 - bound else "missed"}')
    print(f'load average after: {_load()}')


if __name__ == '__main__':
    main()
