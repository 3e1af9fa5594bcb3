"""`evarobot demo`: the paper's two cases (0 kg and 10 kg), bags, figures and metrics in one folder.

The cases run on the live ROS 2 graph (`evarobot run`, lockstep) when rclpy is importable, otherwise
(or with --offline) in the offline simulator; the paper-mode estimator on the 10 kg case is added
offline for comparison. Every case's offline twin is in summary.json, so the two can be compared.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from evarobot_lowlevel.commands.paths import nonempty
from evarobot_lowlevel.errors import EvarobotError

MARKER = '.evarobot-demo'
# (name, payload kg, estimator, live when ROS is there)
CASES = (('payload_0kg_robust', 0.0, 'robust', True), ('payload_10kg_robust', 10.0, 'robust', True),
         ('payload_10kg_paper', 10.0, 'paper', False))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `evarobot demo`."""
    parser.add_argument('--out', default='out/demo', metavar='DIR', type=nonempty,
                        help='output folder (replaced if an earlier demo made it)')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='bag storage')
    parser.add_argument('--seed', type=int, default=0, metavar='N', help='disturbance seed')
    parser.add_argument('--offline', action='store_true', help='offline simulator only, no ROS 2 graph')
    parser.add_argument('--duration', type=float, default=60.0, metavar='S', help='run length (paper: 60 s)')


def _fresh(out: Path) -> None:
    """Empty `out` if an earlier demo made it; refuse to touch anything else."""
    if out.exists():
        if not out.is_dir() or not (out / MARKER).exists():
            raise EvarobotError(f'--out {out}: exists and is not a demo folder: choose another --out')
    try:
        if out.exists():
            shutil.rmtree(out)
        (out / 'bags').mkdir(parents=True)
        (out / MARKER).write_text('made by evarobot demo; replaced on the next run\n')
    except OSError as err:
        raise EvarobotError(f'--out {out}: cannot create the demo folder: {err.strerror or err}') from None


def _live(name: str, payload: float, mode: str, args: argparse.Namespace, bag: Path, out: Path) -> dict:
    """One case on the live graph, in a child `evarobot run` (its own process, DDS on localhost)."""
    summary_file = out / f'{name}.live.json'
    cmd = [sys.executable, '-m', 'evarobot_lowlevel', 'run', '--payload', str(payload), '--estimator', mode,
           '--seed', str(args.seed), '--duration', str(args.duration), '--bag', str(bag),
           '--storage', args.storage, '--json', str(summary_file), '--quiet']
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ['no output'])[-1]
        raise EvarobotError(f'live run of {name} failed (exit {done.returncode}): {tail}')
    print(done.stdout.rstrip())
    return json.loads(summary_file.read_text())


_SHORT = ("from evarobot_lowlevel.sim.params import Scenario\n"
          "short = Scenario().with_overrides({'sim.duration_s': 0.05})\n")


def _compile_kernels(live: bool) -> None:
    """What the cases call, compiled side by side: the offline loop (one kernel for both estimator modes) and,
    for the live cases, what the nodes warm."""
    from evarobot_lowlevel.first_run import compile_side_by_side

    snippets = [_SHORT + 'from evarobot_lowlevel.sim.run import simulate\nsimulate(short)\n']
    if live:
        snippets.append(_SHORT + 'from evarobot_lowlevel.nodes.warm import warm_kernels\nwarm_kernels(short)\n')
    compile_side_by_side(snippets)


def run(args: argparse.Namespace) -> int:
    """Run the cases (live where possible), write their bags, analyze them together."""
    from evarobot_lowlevel.analysis.report import analyze_bags
    from evarobot_lowlevel.first_run import compile_notice
    from evarobot_lowlevel.sim.output.write import write_sim_bag
    from evarobot_lowlevel.sim.params import Scenario
    from evarobot_lowlevel.sim.run import simulate
    from evarobot_lowlevel.sim.summary import format_summary, summarise

    out = Path(args.out)
    _fresh(out)
    live = not args.offline and importlib.util.find_spec('rclpy') is not None
    if not args.offline and not live:
        print('rclpy is not importable: running every case offline')
    with compile_notice('demo') as cold:
        if cold:  # compiled here, where it is said: a live case's child process would compile silently
            _compile_kernels(live)
    summaries: dict[str, dict] = {}
    bags = []
    for name, payload, mode, live_case in CASES:
        scenario = Scenario().with_overrides({'payload.mass_kg': payload, 'estimator.mode': mode,
                                              'disturbance.seed': args.seed, 'sim.duration_s': args.duration})
        log = simulate(scenario)
        offline = summarise(log, scenario.motor.supply_voltage_v)
        bag = out / 'bags' / name
        print(f'== {name} (disturbance {scenario.disturbance.std_nm} N m, seed {args.seed})')
        if live and live_case:
            summaries[name] = {'live': _live(name, payload, mode, args, bag, out), 'offline': offline}
        else:
            write_sim_bag(bag, log, storage=args.storage)
            summaries[name] = {'offline': offline}
            print(format_summary(offline))
        bags.append(bag)
    (out / 'summary.json').write_text(json.dumps(summaries, indent=2) + '\n')
    analyze_bags(bags, out / 'analysis', progress=False)
    where = 'live ROS 2 graph (lockstep) and offline' if live else 'offline simulator'
    print(f'ran on the {where}; bags in {out / "bags"}, figures and metrics.json in {out / "analysis"}, '
          f'summaries in {out / "summary.json"}')
    return 0
