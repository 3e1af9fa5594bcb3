"""Crash study: SIGKILL a recording `evarobot run` (lockstep) or `evarobot sim --bag` at a random moment,
`evarobot recover`, and measure the plant time lost and whether what is kept has a gap.

    .venv/bin/python bench/bench_crash.py [--trials 20] [--domain N] [--what run|sim|both]

run: a probe on the run's domain follows /clock; the plant time at the kill is the newest /clock it had
seen (the recorder can at best have that). Lost = that minus the newest /joint_states stamp recovered.
sim: `evarobot sim --bag --progress` (60 s) reports on stderr the plant time simulated after every
0.25 s piece; it is killed at a moment drawn uniformly over 95 % of the length of a complete run (timed first),
and lost = the last progress line it printed minus the newest /joint_states stamp recovered.
--domain defaults to $ROS_DOMAIN_ID, else a free domain (test/dds_domains.py).
"""

from __future__ import annotations

import argparse
import functools
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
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

    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import CLOCK_QOS

    bag = tmp / 'bag'
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('crash_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    newest = [0]
    node.create_subscription(Clock, '/clock', lambda m: newest.__setitem__(0, max(newest[0], messages.ns_of(m.clock))),
                             CLOCK_QOS)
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


def _sim_cmd(bag: Path) -> list[str]:
    return [sys.executable, '-m', 'evarobot_lowlevel', 'sim', '--progress', '--bag', str(bag)]


def _progress_reader(proc: subprocess.Popen) -> tuple[threading.Thread, list[float]]:
    """A thread keeping the plant times of the `progress:` lines on proc's stderr."""
    seen: list[float] = []

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            if line.startswith('progress: simulated '):
                seen.append(float(line.split()[2]))

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread, seen


def full_sim_wall_s(tmp: Path, domain: int) -> float:
    """Wall time of one complete `evarobot sim --bag` from its first progress line to its exit."""
    proc = subprocess.Popen(_sim_cmd(tmp / 'full'), env=_env(domain), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    thread, seen = _progress_reader(proc)
    while not seen and proc.poll() is None:
        time.sleep(0.002)
    start = time.monotonic()
    proc.wait()
    thread.join()
    shutil.rmtree(tmp / 'full', ignore_errors=True)
    return time.monotonic() - start


def trial_sim(tmp: Path, domain: int, rng: random.Random, span_s: float) -> tuple[float, bool, str]:
    """One `evarobot sim --bag` (60 s) killed at a random moment of its run: (plant s lost, gap-free, note)."""
    bag = tmp / 'bag'
    proc = subprocess.Popen(_sim_cmd(bag), env=_env(domain), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    thread, seen = _progress_reader(proc)
    end = time.monotonic() + 120
    while not seen and time.monotonic() < end and proc.poll() is None:
        time.sleep(0.002)
    time.sleep(rng.uniform(0.0, 0.95 * span_s))  # inside the run (its length varies with the load)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    thread.join()  # every line printed before the kill
    simulated = seen[-1] if seen else 0.0
    if bag.exists():
        return 0.0, True, 'finished before the kill'
    t_ns, text = _recovered(bag, domain)
    if not len(t_ns):
        return simulated, False, f'simulated {simulated:.3f} s, nothing recovered: ' + \
            (text.strip().splitlines() or [''])[-1]
    return simulated - int(t_ns[-1]) / 1e9, _gapless(t_ns, 1_000_000), \
        f'simulated {simulated:.3f} s, kept {t_ns[-1] / 1e9:.3f} s'


def _default_domain() -> int:
    """$ROS_DOMAIN_ID, else a domain no other process holds."""
    if os.environ.get('ROS_DOMAIN_ID', '').isdigit():
        return int(os.environ['ROS_DOMAIN_ID'])
    sys.path.insert(0, str(ROOT / 'test'))
    from dds_domains import free_domain

    return free_domain(keep=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--trials', type=int, default=20)
    parser.add_argument('--domain', type=int, default=None, help='DDS domain (default: $ROS_DOMAIN_ID or a free one)')
    parser.add_argument('--what', choices=('run', 'sim', 'both'), default='both')
    parser.add_argument('--seed', type=int, default=1)
    opts = parser.parse_args()
    domain = opts.domain if opts.domain is not None else _default_domain()
    rng = random.Random(opts.seed)
    kinds = [('run', trial_run), ('sim', trial_sim)]
    for name, trial in kinds:
        if opts.what not in (name, 'both'):
            continue
        if name == 'sim':
            with tempfile.TemporaryDirectory(prefix='crash_full_') as tmp:
                span = full_sim_wall_s(Path(tmp), domain)
            print(f'  sim: a complete 60 s run with --bag takes {span:.2f} s of wall time after its first piece; '
                  f'kills drawn uniformly over it', flush=True)
            trial = functools.partial(trial_sim, span_s=span)
        lost, ok = [], 0
        for i in range(opts.trials):
            tmp = Path(tempfile.mkdtemp(prefix=f'crash_{name}_'))
            try:
                loss, gapless, note = trial(tmp, domain, rng)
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
