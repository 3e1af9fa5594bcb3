"""Bag speed figures for a 60 s run (60 001 samples at 1 ms): writing, reading, fast vs plain paths, estimate.

Run: `.venv/bin/python bench/bench_bag.py [--duration-s 60] [--storage mcap]`.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from rosbags.highlevel import AnyReader

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.sim.output import fast as sim_fast, plain as sim_plain
from evarobot_lowlevel.sim.output.common import times
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.bag.writer import write_series
from evarobot_lowlevel.sim.output.write import write_sim_bag


def timed(func: Callable[[], object]) -> tuple[float, object]:
    """Wall time of one call (s) and its result."""
    start = time.perf_counter()
    result = func()
    return time.perf_counter() - start, result


def plain_read(path: Path, topics: set[str] | None = None) -> int:
    """Read and deserialize every message (of `topics`) with rosbags, as a user without our decoder would."""
    count = 0
    with AnyReader([path], default_typestore=contract.typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns):
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return count


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=60.0)
    parser.add_argument('--storage', default='mcap', choices=contract.STORAGES)
    args = parser.parse_args()
    log = synthetic_log(args.duration_s, 1e-3, payload_at_s=args.duration_s / 3)
    tm = times(log)
    print(f'run: {args.duration_s:g} s, {len(log.time_s)} samples, storage {args.storage}')
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        t_enc_fast, series = timed(lambda: sim_fast.encode(log, tm))
        t_enc_plain, plain = timed(lambda: sim_plain.encode(log, tm))
        count = sum(len(t) for t, _ in series.values())  # type: ignore[union-attr]
        t_w_fast, _ = timed(lambda: write_sim_bag(root / 'fast', log, args.storage))
        t_w_plain, _ = timed(lambda: write_sim_bag(root / 'plain', log, args.storage, fast=False))
        t_store, _ = timed(lambda: write_series(root / 'store', plain, args.storage))  # type: ignore[arg-type]
        print(f'messages: {count}')
        print(f'encode   fast {t_enc_fast:7.3f} s   plain serialize_cdr {t_enc_plain:7.3f} s   '
              f'ratio {t_enc_plain / t_enc_fast:6.1f}x')
        print(f'write    fast {t_w_fast:7.3f} s   plain serialize_cdr {t_w_plain:7.3f} s   '
              f'ratio {t_w_plain / t_w_fast:6.1f}x   (storage alone {t_store:.3f} s)')
        bag = root / 'fast'
        try:
            from evarobot_lowlevel.analysis.report import analyze_bags
        except ImportError:
            analyze_bags = None
        t_plain_read, n = timed(lambda: plain_read(bag))
        print(f'read     plain rosbags AnyReader + deserialize of all {n} messages {t_plain_read:7.3f} s')
        t_plain_js, n_js = timed(lambda: plain_read(bag, {'/joint_states'}))
        print(f'read     plain rosbags AnyReader + deserialize of {n_js} joint_states {t_plain_js:7.3f} s')
        if analyze_bags is not None:
            from evarobot_lowlevel.bag.reader import read_bag
            t_read, _ = timed(lambda: read_bag(bag))
            out = root / 'analysis'
            t_first, _ = timed(lambda: analyze_bags([bag], out, progress=False))
            t_an = min(timed(lambda i=i: analyze_bags([bag], root / f'analysis{i}', progress=False))[0]
                       for i in range(3))
            print(f'read     vectorised read_bag {t_read:7.3f} s   ratio {t_plain_read / t_read:6.1f}x')
            print(f'analyze  metrics + figures {t_an:7.3f} s best of 3, {t_first:.3f} s the first in this process '
                  f'(target <= 2.5 s)')
        from evarobot_lowlevel.replay.estimate import read_input, run_estimator, write_estimate_bag
        from evarobot_lowlevel.sim.params import Scenario
        from evarobot_lowlevel.sim.run import simulate

        scenario = Scenario().with_overrides({'sim.duration_s': args.duration_s})
        t_sim, sim_log = timed(lambda: simulate(scenario))
        sim_bag = root / 'sim'
        write_sim_bag(sim_bag, sim_log, args.storage)  # type: ignore[arg-type]
        t_in, inp = timed(lambda: read_input(sim_bag, copy=True))
        t_est, result = timed(lambda: run_estimator(inp, scenario))  # type: ignore[arg-type]
        t_best = min(timed(lambda: run_estimator(inp, scenario))[0] for _ in range(3))  # type: ignore[arg-type]
        t_out, _ = timed(lambda: write_estimate_bag(root / 'again', inp, result))  # type: ignore[arg-type]
        n_js = result.samples  # type: ignore[union-attr]
        t_class = per_sample_class(inp, scenario)
        print(f'estimate {n_js} joint_states of a {args.duration_s:g} s `evarobot sim` bag '
              f'({scenario.estimator.mode}): read {t_in:6.3f} s, estimator {t_est:6.3f} s the first in this process '
              f'({1e6 * t_est / n_js:.2f} us/sample), {t_best:6.3f} s best of 3 ({1e6 * t_best / n_js:.2f} us/sample), '
              f'write BAG2 {t_out:6.3f} s, total {t_in + t_est + t_out:6.3f} s (simulating it took {t_sim:.3f} s)')
        print(f'estimate the same samples one Estimator.update each and Estimator.estimate at 50 Hz (the live node\'s '
              f'path): {t_class:6.3f} s ({1e6 * t_class / n_js:.2f} us/sample; compiled loop '
              f'{t_class / t_best:.1f}x faster)')
        sim_bag_speed(root, scenario, args.storage)
        shutil.rmtree(root, ignore_errors=True)


def per_sample_class(bag: object, scenario: object) -> float:
    """Wall time of feeding the bag's samples to `Estimator` one call at a time (as estimator_node does)."""
    from evarobot_lowlevel.replay.estimate import publish_every
    from evarobot_lowlevel.replay.inputs import estimator_inputs
    from evarobot_lowlevel.estimation.estimator import Estimator

    inp = estimator_inputs(bag)  # type: ignore[arg-type]
    est = Estimator(scenario.estimator, scenario.estimator_model())  # type: ignore[attr-defined]
    every = publish_every(scenario)  # type: ignore[arg-type]
    cols = [inp[k].tolist() for k in ('vel_left', 'vel_right', 'effort_left', 'effort_right', 'v_ref', 'w_ref',
                                      'stamp_ns')]
    start = time.perf_counter()
    for i, (vl, vr, el, er, v, w, stamp) in enumerate(zip(*cols)):
        est.update(vl, vr, el, er, v, w, stamp_ns=stamp)
        if i % every == 0:
            est.estimate()
    return time.perf_counter() - start


def sim_bag_speed(root: Path, scenario: object, storage: str, repeats: int = 3) -> None:
    """`evarobot sim --bag` before (simulate all, then write) and now (in 0.25 s pieces), alternated."""
    from evarobot_lowlevel.sim.output.stream import write_sim_bag_streaming
    from evarobot_lowlevel.sim.run import simulate

    once, pieces = [], []
    for i in range(repeats):
        t, _ = timed(lambda: write_sim_bag(root / f'once{i}', simulate(scenario), storage))  # type: ignore[arg-type]
        once.append(t)
        t, _ = timed(lambda: write_sim_bag_streaming(root / f'pieces{i}', scenario, storage))  # type: ignore[arg-type]
        pieces.append(t)
    a, b = min(once), min(pieces)
    print(f'sim --bag  simulate then write {a:7.3f} s   in 0.25 s pieces (crash-safe) {b:7.3f} s   '
          f'ratio {b / a:5.2f}x (best of {repeats}, alternated)')


if __name__ == '__main__':
    main()
