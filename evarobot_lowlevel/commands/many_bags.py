"""The many-bags mode of `evarobot analyze` and `evarobot estimate`: one row per bag, the bags as Dask tasks
(docs/bags.md, "Many bags")."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from evarobot_lowlevel.commands.dask_flags import add_dask_arguments, check_dask_arguments
from evarobot_lowlevel.commands.paths import check_output, replacing
from evarobot_lowlevel.errors import ParameterError


def add_table_arguments(parser: argparse.ArgumentParser) -> None:
    """--table, --scheduler and --workers."""
    parser.add_argument('--table', action='store_true',
                        help='one row per bag: bags.parquet and summary.md in --out DIR, one Dask task per bag')
    add_dask_arguments(parser, workers_low=0, workers_help='many bags: worker processes of the embedded '
                       'LocalCluster (default: one per core, at most one per bag; 0: all in this process)')


def wants_table(args: argparse.Namespace, *, several: bool) -> bool:
    """Whether the command runs in many-bags mode: --table, --scheduler or --workers, a folder of bags among
    the inputs, or (with `several`) more than one input."""
    from evarobot_lowlevel.many_bags.inputs import is_folder_of_bags

    return (args.table or args.scheduler is not None or args.workers is not None
            or (several and len(args.bags) > 1) or any(is_folder_of_bags(Path(b)) for b in args.bags))


def refuse(args: argparse.Namespace, flags: Sequence[str]) -> None:
    """ParameterError for a single-bag flag given in many-bags mode."""
    for flag in flags:
        if getattr(args, flag.lstrip('-').replace('-', '_')) not in (None, False):
            raise ParameterError(f'{flag}: not with many bags (one row per bag in --out DIR)')


def run_table(kind: str, args: argparse.Namespace, options: object = None, other_inputs: Sequence[str] = ()) -> int:
    """Every bag's row into --out DIR (bags.parquet, summary.md); print where they are."""
    from evarobot_lowlevel.cluster import Progress, require_study_extra
    from evarobot_lowlevel.many_bags.inputs import expand

    check_dask_arguments(args)
    bags = expand(args.bags)
    first = Path(args.bags[0])
    out = Path(args.out) if args.out else first.with_name(f'{first.name}_{kind}_table')
    output = check_output(out, '--out', folder=True, overwrite=args.overwrite,
                          inputs=[*args.bags, *bags, *other_inputs])
    require_study_extra()
    from evarobot_lowlevel.many_bags.table import SUMMARY, TABLE, run_rows, write_table

    in_process = args.workers == 0 or (args.scheduler is None and args.workers is None and len(bags) == 1)
    bar = None if args.no_progress else Progress(kind, len(bags), 'bags')
    rows, info = run_rows(kind, bags, options, in_process=in_process, scheduler=args.scheduler,  # type: ignore[arg-type]
                          workers=args.workers or None, progress=bar)
    with replacing([output]):
        write_table(kind, rows, out)
    errors = sum(1 for r in rows if r['error'] is not None)
    where = ('in this process' if in_process else
             f'on {info["workers"]} workers ({info["start_s"]:.1f} s of it starting them)')
    print(f'{kind}: {len(rows)} bags ({errors} unreadable) in {info["compute_s"]:.1f} s {where}')
    print(f'  {out / TABLE}\n  {out / SUMMARY}')
    sys.stdout.flush()
    return 0
