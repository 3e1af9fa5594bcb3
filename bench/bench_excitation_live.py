"""Excitation on demand in the live graph: `evarobot run` (lockstep) with trajectory.excitation auto against off.

Runs: seeds first_seed + i, payload 10 (i mod 11) / 10 kg (the seeds and payloads of bench_excitation.py),
the default 60 s eight, robust estimator, disturbance.std_nm 0.1. Per run and mode: whether the payload
estimate (estimator/inertia in the bag) is within +-0.5 kg of the truth at every 0.1 s sample from 20 s, the
tracking RMS, and the excitation's seconds active (the trajectory node's last status); beside them the same
figures of the offline loop (`bench_excitation.one_run`) for the same scenario. Each live run takes 1.5 min of wall time on
the 2-core machine when it is idle, about 4 min when it is shared. Prints a Markdown table and the command.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_excitation import FROM_S, SAMPLE_S, WITHIN_KG, one_run
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from dds_domains import free_domain  # noqa: E402 - a DDS domain of its own for each run
from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.sim.params import Scenario

SETTINGS = {'disturbance.std_nm': 0.1}
MODES = ('off', 'auto')
TRAJECTORY_STATUS = contract.status_name('', contract.TRAJECTORY_NODE)


def live_run(sc_flat: dict[str, object], seed: int, payload_kg: float, folder: Path) -> dict[str, float]:
    """One `evarobot run` in lockstep: within, tracking RMS (m), seconds active."""
    bag, out = folder / 'bag', folder / 'run.json'
    sets = [a for key, value in sc_flat.items() for a in ('--set', f'{key}={value}')]
    cmd = [sys.executable, '-m', 'evarobot_lowlevel', 'run', '--duration', '60', '--seed', str(seed),
           '--payload', str(payload_kg), '--quiet', *sets, '--bag', str(bag), '--json', str(out)]
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_DOMAIN_ID': str(free_domain())}
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise SystemExit(f'bench_excitation_live: evarobot run failed: {proc.stderr.strip().splitlines()[-1:]}')
    robot = json.loads(out.read_text())['robots'][0]
    robot_kg = robot['true_mass_kg'] - robot['true_payload_kg']
    data = read_bag(bag, topics=[], raw_topics=['/estimator/inertia', '/diagnostics'])
    ts = contract.typestore()
    errors = []
    for raw in data.topics['/estimator/inertia'].raw:
        msg = ts.deserialize_cdr(bytes(raw), 'geometry_msgs/msg/InertiaStamped')
        t_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        tick = t_s / SAMPLE_S
        if t_s >= FROM_S - 1e-9 and abs(tick - round(tick)) < 1e-6:
            errors.append(abs(msg.inertia.m - robot_kg - payload_kg))
    active_s = 0.0
    for raw in data.topics['/diagnostics'].raw:
        for st in ts.deserialize_cdr(bytes(raw), 'diagnostic_msgs/msg/DiagnosticArray').status:
            if st.name == TRAJECTORY_STATUS:
                active_s = float({kv.key: kv.value for kv in st.values}['excitation_active_s'])
    return {'within': float(bool(errors) and max(errors) <= WITHIN_KG), 'rms_m': robot['tracking_rms_m'],
            'active_s': active_s}


def main(argv: list[str] | None = None) -> int:
    """Run the seeds live and offline, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=6, help='runs per mode')
    parser.add_argument('--first-seed', type=int, default=8000, help='first seed (held out)')
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    res: dict[tuple[str, str], list[dict[str, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in MODES:
            flat = {**SETTINGS, 'trajectory.excitation': mode}
            for i in range(args.seeds):
                seed, payload_kg = args.first_seed + i, 10.0 * (i % 11) / 10.0
                folder = Path(tmp) / f'{mode}_{seed}'
                folder.mkdir()
                res.setdefault((mode, 'live'), []).append(live_run(flat, seed, payload_kg, folder))
                sc = Scenario().with_overrides({**flat, 'disturbance.seed': seed, 'payload.mass_kg': payload_kg})
                res.setdefault((mode, 'offline'), []).append(one_run(sc))
    print(f'`python bench/bench_excitation_live.py --seeds {args.seeds} --first-seed {args.first_seed}` (seeds '
          f'{args.first_seed}-{args.first_seed + args.seeds - 1}, payload 0-{10.0 * min(args.seeds - 1, 10) / 10:g} kg, '
          '60 s eight, robust, 0.1 N m)\n')
    print('| excitation | graph | runs | within +-0.5 kg from 20 s | tracking RMS (mm): mean / max | '
          'RMS - off, same seed: mean / max (mm) | active (s): mean / max |')
    print('|---|---|---|---|---|---|---|')
    for (mode, graph), rs in res.items():
        rms = np.array([r['rms_m'] for r in rs])
        base = np.array([r['rms_m'] for r in res[('off', graph)]])
        diff = '-' if mode == 'off' else f'{1e3 * np.mean(rms - base):+.2f} / {1e3 * np.max(rms - base):+.2f}'
        active = np.array([r['active_s'] for r in rs])
        print(f'| {mode} | {graph} | {len(rs)} | {int(sum(r["within"] for r in rs))} of {len(rs)} | '
              f'{1e3 * np.mean(rms):.3f} / {1e3 * np.max(rms):.3f} | {diff} | {np.mean(active):.1f} / '
              f'{np.max(active):.1f} |')
    print(f'\nBench wall time {time.perf_counter() - t0:.0f} s.')
    return 0


if __name__ == '__main__':
    sys.exit(main())
