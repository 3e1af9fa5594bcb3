"""`evarobot study SPEC.yaml --out DIR`: a Monte Carlo study as Dask tasks (docs/studies.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from evarobot_lowlevel.commands.dask_flags import add_dask_arguments, check_dask_arguments, whole_number
from evarobot_lowlevel.commands.paths import nonempty


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `evarobot study`."""
    parser.add_argument('spec', metavar='SPEC.yaml', type=nonempty, help='the study file (docs/studies.md)')
    parser.add_argument('--out', metavar='DIR', type=nonempty, required=True,
                        help='output folder (new, empty, or an earlier run of a study: finished chunks are kept)')
    add_dask_arguments(parser)
    parser.add_argument('--chunk-size', type=whole_number(1), metavar='RUNS',
                        help="runs per task (default: the study file's chunk_size, else 16)")
    parser.add_argument('--quiet', action='store_true', help='no progress line')


def run(args: argparse.Namespace) -> int:
    """Validate the study file, run what is not done yet, print where the results are."""
    from evarobot_lowlevel.study.engine import run_study
    from evarobot_lowlevel.study.spec import load_study

    check_dask_arguments(args)
    study = load_study(args.spec)
    quiet = (lambda *a: None) if args.quiet else None
    timing = run_study(study, Path(args.out), scheduler=args.scheduler, workers=args.workers,
                       chunk_size=args.chunk_size, progress=quiet)
    out = Path(args.out)
    print(f'{study.name}: {study.runs} runs in {timing["chunks"]} chunks ({timing["computed_chunks"]} computed, '
          f'{timing["skipped_chunks"]} done before) in {timing["compute_s"]:.1f} s'
          + (f' on {timing["workers"]} workers' if 'workers' in timing else ''))
    print(f'  {out / "results.parquet"}\n  {out / "summary.md"}')
    sys.stdout.flush()
    return 0
