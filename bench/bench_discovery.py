"""Bench: how long outside rclpy processes started beside `evarobot run` take to see the graph's nodes.

    .venv/bin/python bench/bench_discovery.py [--outside 10] [--load]

Starts `evarobot run --mode realtime` (one process, its own localhost-only domain), waits until its
plant logs its start (the graph's nodes are up and matched), then starts N outside processes 1-3 s apart in all (each a plain rclpy node in the same
domain that polls the graph every 10 ms). Each reports the seconds from its rclpy.init() until its
graph lists the plant, controller, estimator and trajectory nodes (and the seconds from its start,
imports included). `--load` runs a busy loop on every core meanwhile. Issue 33 saw 4 of about 10 such
processes see no node for 30-40 s.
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

from bench_graph import _load

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from dds_domains import free_domain  # noqa: E402 - the test helpers' domain locks

WANTED = ('plant', 'controller', 'estimator', 'trajectory')
OUTSIDE = f'''
import json, sys, time
t_start = time.monotonic()
import rclpy
rclpy.init()
t_init = time.monotonic()
node = rclpy.create_node('outside_%d' % int(sys.argv[1]))
wanted = set({WANTED!r})
seen = None
while time.monotonic() - t_init < float(sys.argv[2]):
    names = {{n for n, _ in node.get_node_names_and_namespaces()}}
    if wanted <= names:
        seen = time.monotonic()
        break
    time.sleep(0.01)
print(json.dumps({{'after_init_s': None if seen is None else seen - t_init,
                  'after_start_s': None if seen is None else seen - t_start}}))
node.destroy_node()
rclpy.shutdown()
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--outside', type=int, default=10, help='outside processes')
    parser.add_argument('--load', action='store_true', help='a busy loop on every core meanwhile')
    parser.add_argument('--give-up', type=float, default=60.0, help='an outside process stops looking after (s)')
    parser.add_argument('--domain', type=int, help='DDS domain (default: a free one, test/dds_domains.py)')
    opts = parser.parse_args()
    domain = opts.domain or free_domain(keep=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(os.cpu_count() or 1)
            ] if opts.load else []
    log = Path(tempfile.mkdtemp()) / 'run.log'
    with open(log, 'w') as out:
        graph = subprocess.Popen([sys.executable, '-m', 'evarobot_lowlevel', 'run', '--mode', 'realtime',
                                  '--duration', str(opts.give_up + 30)], env=env, stdout=out, stderr=out)
    outside: list[subprocess.Popen] = []
    try:
        t0 = time.monotonic()
        while 'started in realtime mode' not in log.read_text():  # the graph's own start: imports, kernels
            if graph.poll() is not None or time.monotonic() - t0 > 600:
                raise SystemExit(f'evarobot run did not start: {log.read_text()[-2000:]}')
            time.sleep(0.1)
        print(f'load average: {_load()}; the graph stepping {time.monotonic() - t0:.1f} s after its start; '
              f'{opts.outside} outside processes{", a busy loop on every core" if opts.load else ""}')
        gap = 2.0 / max(1, opts.outside - 1)
        for i in range(opts.outside):
            outside.append(subprocess.Popen([sys.executable, '-c', OUTSIDE, str(i), str(opts.give_up)], env=env,
                                            stdout=subprocess.PIPE, text=True))
            time.sleep(gap)
        times = []
        for proc in outside:
            out, _ = proc.communicate(timeout=opts.give_up + 60)
            times.append(json.loads(out.strip().splitlines()[-1]))
    finally:
        for proc in [*outside, graph, *busy]:
            if proc.poll() is None:
                proc.terminate()
        for proc in [*outside, graph, *busy]:
            proc.wait()
    after_init = [t['after_init_s'] for t in times]
    seen = sorted(t for t in after_init if t is not None)
    print('  seconds from rclpy.init() to the four nodes: ' +
          ' '.join('never' if t is None else f'{t:.2f}' for t in after_init))
    print('  seconds from the process start (imports too): ' +
          ' '.join('never' if t['after_start_s'] is None else f'{t["after_start_s"]:.2f}' for t in times))
    if seen:
        print(f'  median {seen[len(seen) // 2]:.2f} s, max {seen[-1]:.2f} s; over 5 s: '
              f'{sum(t > 5 for t in seen)}; never within {opts.give_up:g} s: {len(after_init) - len(seen)}')
    print(f'load average after: {_load()}')


if __name__ == '__main__':
    main()
