"""Bench of the live graph: lockstep steps/s, recorder published-vs-recorded counts, realtime pacing, async lateness.

    .venv/bin/python bench/bench_graph.py [--duration 20] [--realtime-duration 60] [--domain N] [--quick]

Lockstep: one process (EventsExecutor, the default; SingleThreadedExecutor; /clock every step as the
offline bags) against one process per node (`--processes separate`, both executors).

Runs `evarobot run` as a child process (its own DDS domain, localhost only) and reads its JSON summary.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def run(args: list[str], domain: int) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run.json'
        args = [a.replace('{tmp}', tmp) for a in args]
        cmd = [sys.executable, '-m', 'evarobot_lowlevel', 'run', '--quiet', '--json', str(out), *args]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f'evarobot run failed: {proc.stderr.strip()}')
        return json.loads(out.read_text())


def _load() -> str:
    """The load averages (1, 5, 15 min): the machine is shared, so figures are read as ratios."""
    one, five, fifteen = os.getloadavg()
    return f'{one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=20.0, help='lockstep plant time (s)')
    parser.add_argument('--realtime-duration', type=float, default=60.0, help='realtime and async runs (s), 0 = skip')
    parser.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID') or os.getpid() % 101 + 1),
                        help='DDS domain (default: $ROS_DOMAIN_ID)')
    parser.add_argument('--quick', action='store_true', help='skip the slower variants')
    parser.add_argument('--recorder-repeats', type=int, default=3, help='alternated runs with and without recorder')
    opts = parser.parse_args()
    dur = str(opts.duration)
    print(f'lockstep, {opts.duration:g} s plant time')
    variants = [('one process, EventsExecutor (default: /clock every 10 steps)', []),
                ('one process, EventsExecutor, /clock every step', ['--clock-every', '1'])]
    if not opts.quick:
        variants += [('one process, SingleThreadedExecutor', ['--executor', 'single']),
                     ('separate processes, EventsExecutor', ['--processes', 'separate']),
                     ('separate processes, SingleThreadedExecutor', ['--processes', 'separate', '--executor', 'single'])]
    for label, extra in variants:
        res = run(['--duration', dur, *extra], opts.domain)
        r = res['robots'][0]
        print(f'  {label:62s} {res["steps_per_s"]:8.0f} steps/s  ({r["timeouts"]} lockstep timeouts)')
    print(f'  load before the recorder runs: {_load()}')
    bare, rec = [], []
    for _ in range(opts.recorder_repeats):  # alternated, so both see the same load
        bare.append(run(['--duration', dur], opts.domain)['steps_per_s'])
        res = run(['--duration', dur, '--bag', '{tmp}/bag'], opts.domain)
        rec.append(res['steps_per_s'])
    ratios = [r / b for r, b in zip(rec, bare)]
    print(f'  {"one process, EventsExecutor, with recorder":62s} {max(rec):8.0f} steps/s (best of '
          f'{len(rec)}: {", ".join(f"{v:.0f}" for v in rec)})')
    print(f'  {"  the same without recorder, alternated":62s} {max(bare):8.0f} steps/s '
          f'({", ".join(f"{v:.0f}" for v in bare)})')
    print(f'  with / without recorder: median ratio {sorted(ratios)[len(ratios) // 2]:.3f} '
          f'({", ".join(f"{v:.3f}" for v in ratios)}); load after: {_load()}')
    robot = res['robots'][0]
    steps = robot['steps']
    expected = {'/joint_states': steps + 1, '/clock': steps // 10 + 1, '/wheel_voltage': steps,
                '/wheel_voltage_cmd': steps + 1, '/wheel_speed_reference': steps + 1, '/cmd_vel': steps + 2}
    print('  recorder: topic, published, recorded, lost')
    for topic, count in sorted(robot['recorded'].items()):
        pub = expected.get(topic)
        lost = '' if pub is None else str(max(0, pub - count))
        print(f'    {topic:32s} {pub if pub is not None else "-":>8} {count:8d} {lost:>6}')
    if opts.realtime_duration > 0:
        dur = opts.realtime_duration
        res = run(['--duration', str(dur), '--mode', 'realtime'], opts.domain)
        r = res['robots'][0]
        print(f'realtime (lockstep paced at factor 1) {dur:g} s: wall {res["stepping_wall_s"]:.3f} s '
              f'({100 * (res["stepping_wall_s"] / dur - 1):+.2f} %), factor achieved '
              f'{res["achieved_real_time_factor"]:.4f}, {r["late_steps"]} late steps, {r["zero_voltage_steps"]} steps at 0 V')
        res = run(['--duration', str(dur), '--mode', 'async'], opts.domain)
        r = res['robots'][0]
        share = r['late_steps'] / max(1, r['steps'])
        print(f'async (free-running wall clock) {dur:g} s: {r["steps"]} steps, late {r["late_steps"]} ({100 * share:.2f} %), '
              f'command latency p50 {r["latency_p50_s"] * 1e6:.0f} us, p99 {r["latency_p99_s"] * 1e6:.0f} us, '
              f'{r["zero_voltage_steps"]} steps at 0 V, tracking {r["tracking_rms_m"] * 1e3:.2f} mm RMS')

if __name__ == '__main__':
    main()
