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
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from evarobot_lowlevel.commands.paths import nonempty
from evarobot_lowlevel.errors import EvarobotError
from evarobot_lowlevel.interrupts import PARENT_PID_ENV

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


class _LiveCase:
    """One case on the live graph in a child `evarobot run` (its own process, DDS on localhost), started now."""

    def __init__(self, name: str, payload: float, mode: str, args: argparse.Namespace, bag: Path, out: Path,
                 domain: int | None, lock_fd: int | None) -> None:
        """Start the child; `domain`: its ROS_DOMAIN_ID (None: this process's), held by `lock_fd` until stop."""
        self.name, self.summary_file, self.lock_fd = name, out / f'{name}.live.json', lock_fd
        cmd = [sys.executable, '-m', 'evarobot_lowlevel', 'run', '--payload', str(payload), '--estimator', mode,
               '--seed', str(args.seed), '--duration', str(args.duration), '--bag', str(bag),
               '--storage', args.storage, '--json', str(self.summary_file), '--quiet']
        env = dict(os.environ, **{PARENT_PID_ENV: str(os.getpid())})  # it ends with the demo, even a killed one
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        if domain is not None:
            env['ROS_DOMAIN_ID'] = str(domain)
        self.stdout = self.stderr = None
        try:
            self.stdout = tempfile.TemporaryFile('w+')
            self.stderr = tempfile.TemporaryFile('w+')
            self.child = subprocess.Popen(cmd, env=env, stdout=self.stdout, stderr=self.stderr, text=True)
        except OSError:
            for stream in (self.stdout, self.stderr):
                if stream is not None:
                    stream.close()
            raise

    def finish(self) -> tuple[str, dict]:
        """Wait for the child: (what it printed, its summary); EvarobotError naming the case if it failed."""
        code = self.child.wait()
        self.stdout.seek(0)
        self.stderr.seek(0)
        printed, errors = self.stdout.read().rstrip(), self.stderr.read().strip()
        self.stdout.close()
        self.stderr.close()
        if code != 0:
            tail = re.sub(r'\x1b\[[0-9;]*m', '', (errors.splitlines() or ['no output'])[-1])  # no colour codes
            raise EvarobotError(f'live run of {self.name} failed (exit {code}): {tail}')
        return printed, json.loads(self.summary_file.read_text())

    def stop(self) -> None:
        """End the child if it still runs (another case failed, or the demo was interrupted)."""
        if self.child.poll() is None:
            self.child.terminate()
            try:
                self.child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.child.kill()
                self.child.wait()
        if self.lock_fd is not None:
            os.close(self.lock_fd)
            self.lock_fd = None


def _start_live(cases: list[tuple[str, float, str, Path]], args: argparse.Namespace, out: Path) -> list[_LiveCase]:
    """Start every live case side by side: the first on this process's DDS domain, each other one on a free
    domain of its own (held by its lock until the demo ends), since two lockstep graphs on one domain fight."""
    from evarobot_lowlevel.commands.domains import env_domain, lock_domain

    own = env_domain()
    started: list[_LiveCase] = []
    for index, (name, payload, mode, bag) in enumerate(cases):
        domain = lock_fd = None
        if index > 0:
            try:
                domain, lock_fd = lock_domain({own} if own is not None else (), start=os.getpid() + index)
            except OSError as err:
                for case in started:
                    case.stop()
                raise EvarobotError(f'live case {name}: {err}') from None
        try:
            started.append(_LiveCase(name, payload, mode, args, bag, out, domain, lock_fd))
        except OSError as err:  # no process or no temp file for its output (a full temp folder)
            if lock_fd is not None:
                os.close(lock_fd)
            for case in started:
                case.stop()
            raise EvarobotError(f'live case {name}: cannot start its evarobot run: {err.strerror or err}') from None
    return started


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
    bags, printed, offline_logs, live_cases = [], {}, {}, []
    for name, payload, mode, live_case in CASES:
        scenario = Scenario().with_overrides({'payload.mass_kg': payload, 'estimator.mode': mode,
                                              'disturbance.seed': args.seed, 'sim.duration_s': args.duration})
        log = simulate(scenario)
        summaries[name] = {'offline': summarise(log, scenario.motor.supply_voltage_v)}
        bags.append(out / 'bags' / name)
        printed[name] = f'== {name} (disturbance {scenario.disturbance.std_nm} N m, seed {args.seed})'
        if live and live_case:
            live_cases.append((name, payload, mode, bags[-1]))
        else:
            offline_logs[name] = log
    children = _start_live(live_cases, args, out) if live_cases else []
    if children:
        print(f'running {len(children)} live case{"s" if len(children) > 1 else ""} side by side (lockstep, about '
              f'{max(10, round(0.75 * args.duration))} s) ...', flush=True)
    try:
        for name, log in offline_logs.items():  # while the live cases run
            write_sim_bag(out / 'bags' / name, log, storage=args.storage)
            printed[name] += '\n' + format_summary(summaries[name]['offline'])
        for child in children:
            text, live_summary = child.finish()
            printed[child.name] += '\n' + text
            summaries[child.name] = {'live': live_summary, **summaries[child.name]}
    finally:
        for child in children:
            child.stop()
    for name, *_ in CASES:
        print(printed[name])
    (out / 'summary.json').write_text(json.dumps(summaries, indent=2) + '\n')
    analyze_bags(bags, out / 'analysis', progress=False)
    where = 'live ROS 2 graph (lockstep) and offline' if live else 'offline simulator'
    print(f'ran on the {where}; bags in {out / "bags"}, figures and metrics.json in {out / "analysis"}, '
          f'summaries in {out / "summary.json"}')
    return 0
