"""`evarobot study` on Dask against batch mode in-process (issue 34), measured side by side in one run.

A study of CASES x PAYLOADS x SEEDS runs of 60 s, in chunks of `--chunk-size`:
- in-process: `simulate_batch` on the same chunks, one after the other, on 1 and on 2 numba threads;
- the study on an embedded LocalCluster of 1 and of 2 worker processes (whole `run_study`: cluster start,
  kernel warm-up, tasks, part files, results.parquet, summary.md), each into a new folder.
Prints the wall times, 2 workers / 1 worker, and each study's overhead over in-process batch mode.

    .venv/bin/python bench/bench_study.py [--seeds 25] [--chunk-size 25] [--duration 60]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numba

from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.study.chunks import make_chunks, warm_kernels
from evarobot_lowlevel.study.engine import run_study
from evarobot_lowlevel.study.spec import parse_study


def study_tree(seeds: int, chunk: int, duration_s: float) -> dict:
    """3 cases x 4 payloads x `seeds` seeds, robust estimator."""
    return {'name': 'bench', 'duration_s': duration_s, 'base': {'estimator.mode': 'robust'},
            'cases': {'default': {}, 'std 0.1 N·m': {'disturbance.std_nm': 0.1},
                      '2464 counts, 100 Hz': {'encoder.counts_per_rev': 2464, 'joint_states.rate_hz': 100.0}},
            'payloads': [0.0, 3.0, 6.0, 10.0], 'seeds': {'start': 0, 'count': seeds}, 'chunk_size': chunk,
            'metrics': ['final_payload_error_kg', {'kind': 'within_share', 'tol_kg': 0.5, 'from_s': 10},
                        'tracking_rms_mm']}


def in_process(study, threads: int) -> float:
    """Wall time of simulate_batch over the study's chunks in this process."""
    numba.set_num_threads(threads)
    start = time.perf_counter()
    for chunk in make_chunks(study):
        base = Scenario.from_flat({**chunk.definition['scenario'], 'disturbance.seed': 0})
        simulate_batch([base.with_overrides({'disturbance.seed': s}) for s in chunk.seeds],
                       log_rate_hz=study.log_rate_hz)
    return time.perf_counter() - start


def on_dask(study, workers: int, folder: Path) -> float:
    """Wall time of the whole study on a LocalCluster of `workers` processes."""
    start = time.perf_counter()
    run_study(study, folder / f'w{workers}', workers=workers, progress=lambda *a: None)
    return time.perf_counter() - start


def main() -> int:
    """Measure and print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', type=int, default=25)
    parser.add_argument('--chunk-size', type=int, default=25)
    parser.add_argument('--duration', type=float, default=60.0)
    args = parser.parse_args()
    study = parse_study(study_tree(args.seeds, args.chunk_size, args.duration))
    warm_kernels()
    robot_steps = study.runs * study.duration_s / 0.001
    print(f'{study.runs} runs of {study.duration_s:g} s in {len(make_chunks(study))} chunks of '
          f'{study.chunk_size}; one run each, side by side\n')
    with tempfile.TemporaryDirectory() as tmp:
        t_in1 = in_process(study, 1)
        t_w1 = on_dask(study, 1, Path(tmp))
        t_w2 = on_dask(study, 2, Path(tmp))
        t_in2 = in_process(study, 2)
        same = (Path(tmp) / 'w1' / 'results.parquet').read_bytes() == (Path(tmp) / 'w2' / 'results.parquet').read_bytes()
    print('| what | wall s | M robot-steps/s |')
    print('|---|---|---|')
    for name, t in [('in-process simulate_batch, 1 thread', t_in1), ('study, LocalCluster 1 worker', t_w1),
                    ('study, LocalCluster 2 workers', t_w2), ('in-process simulate_batch, 2 threads', t_in2)]:
        print(f'| {name} | {t:.2f} | {robot_steps / t / 1e6:.2f} |')
    print(f'\n2 workers / 1 worker: {t_w1 / t_w2:.2f}x; overhead over in-process: 1 worker '
          f'{100 * (t_w1 / t_in1 - 1):+.1f} %, 2 workers vs 2 threads {100 * (t_w2 / t_in2 - 1):+.1f} %; '
          f'results.parquet of 1 and 2 workers identical: {same}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
