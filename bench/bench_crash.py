"""Crash study: SIGKILL a recording `evarobot run` (lockstep) or `evarobot sim --bag` at a random moment,
`evarobot recover`, and measure the plant time lost and whether what is kept has a gap.

    .venv/bin/python bench/bench_crash.py [--trials 20] [--domain 230] [--what run|sim|both]

run: a probe on the run's domain follows /clock; the plant time at the kill is the newest /clock it had
seen (the recorder can at best have that). Lost = that minus the newest /joint_states stamp recovered.
sim: lost = the simulated duration minus the newest /joint_states stamp recovered (the simulator computes
the whole run before it writes; see the report).
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _env(domain: int) -> dict[str, str]:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain))


def _recovered(bag: Path, domain: int) -> tuple[np.ndarray, str]:
    """joint_states bag times (ns) after `evarobot recover`, and recover's output."""
    from evarobot_lowlevel.bag.reader import read_bag

    done = subprocess.run([sys.executable, '-m', 'evarobot_lowlevel', 'recover', str(bag)], env=_env(domain),
                          capture_output=True, text=True, cwd=ROOT)
    target = bag
    if done.returncode != 0:
        return np.zeros(0, np.int64), done.stdout + done.stderr
    js = read_bag(target, ['/joint_states']).topics.get('/joint_states')
    return (js.t_ns if js is not None else np.zeros(0, np.int64)), done.stdout


def _gapless(t_ns: np.ndarray, period_ns: int) -> bool:
    return len(t_ns) > 0 and int(t_ns[0]) == 0 and bool(np.all(np.diff(t_ns) == period_ns))


def trial_run(tmp: Path, domain: int, rng: random.Random) -> tuple[float, bool, str]:
    """One killed lockstep run: (plant seconds lost, kept prefix gap-free, note)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from evarobot_lowlevel.nodes import common

    bag = tmp / 'bag'
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('crash_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    newest = [0]
    node.create_subscription(Clock, '/clock', lambda m: newest.__setitem__(0, max(newest[0], common.ns_of(m.clock))),
                             common.CLOCK_QOS)
    proc = subprocess.Popen([sys.executable, '-m', 'evarobot_lowlevel', 'run', '--duration', '40', '--quiet',
                             '--clock-every', '1', '--bag', str(bag)], env=_env(domain), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        end = time.monotonic() + 120
        while newest[0] < 1_000_000_000 and time.monotonic() < end:  # wait for 1 s of plant time
            ex.spin_once(timeout_sec=0.01)
        wait = rng.uniform(0.0, 5.0)
        stop = time.monotonic() + wait
        while time.monotonic() < stop:
            ex.spin_once(timeout_sec=0.005)
        os.killpg(proc.pid, signal.SIGKILL)
        killed_ns = newest[0]
        proc.wait()
        quiet_until = time.monotonic() + 0.5  # take every /clock delivered before the kill
        last = newest[0]
        while time.monotonic() < quiet_until:
            ex.spin_once(timeout_sec=0.01)
            if newest[0] != last:
                last, quiet_until = newest[0], time.monotonic() + 0.5
        killed_ns = max(killed_ns, newest[0])
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    t_ns, text = _recovered(bag, domain)
    if not len(t_ns):
        return killed_ns / 1e9, False, 'nothing recovered: ' + text.strip().splitlines()[-1]
    return (killed_ns - int(t_ns[-1])) / 1e9, _gapless(t_ns, 1_000_000), f'killed at {killed_ns / 1e9:.3f} s'


def trial_sim(tmp: Path, domain: int, rng: random.Random) -> tuple[float, bool, str]:
    """One killed `evarobot sim --bag` (60 s) during its bag writing: (plant seconds lost, gap-free, note)."""
    bag = tmp / 'bag'
    proc = subprocess.Popen([sys.executable, '-m', 'evarobot_lowlevel', 'sim', '--bag', str(bag)], env=_env(domain),
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 120
    while not list(tmp.glob('bag.partial-*/bag/*.mcap')) and time.monotonic() < end and proc.poll() is None:
        time.sleep(0.002)
    time.sleep(rng.uniform(0.0, 0.8))
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    if bag.exists():
        return 0.0, True, 'finished before the kill'
    t_ns, text = _recovered(bag, domain)
    if not len(t_ns):
        return 60.0, False, 'nothing recovered: ' + (text.strip().splitlines() or [''])[-1]
    return 60.0 - int(t_ns[-1]) / 1e9, _gapless(t_ns, 1_000_000), f'kept {t_ns[-1] / 1e9:.3f} s'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=20)
    parser.add_argument('--domain', type=int, default=230)
    parser.add_argument('--what', choices=('run', 'sim', 'both'), default='both')
    parser.add_argument('--seed', type=int, default=1)
    opts = parser.parse_args()
    rng = random.Random(opts.seed)
    kinds = [('run', trial_run), ('sim', trial_sim)]
    for name, trial in kinds:
        if opts.what not in (name, 'both'):
            continue
        lost, ok = [], 0
        for i in range(opts.trials):
            tmp = Path(tempfile.mkdtemp(prefix=f'crash_{name}_'))
            try:
                loss, gapless, note = trial(tmp, opts.domain, rng)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            lost.append(loss)
            ok += gapless
            print(f'  {name} trial {i:2d}: lost {loss:7.3f} s plant time, gap-free {gapless}  ({note})', flush=True)
        arr = np.asarray(lost)
        print(f'{name}: {opts.trials} trials, lost plant time median {np.median(arr):.3f} s, max {arr.max():.3f} s, '
              f'<= 1 s in {(arr <= 1.0).sum()}/{opts.trials}, gap-free {ok}/{opts.trials}', flush=True)


if __name__ == '__main__':
    main()
