"""`evarobot analyze BAG... [--out DIR]`: metrics.json and PNG figures from one or more bags, or with `--table`
one row per bag (commands/many_bags.py)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from evarobot_lowlevel.commands.many_bags import add_table_arguments, run_table, wants_table
from evarobot_lowlevel.commands.paths import add_overwrite, check_output, nonempty, replacing


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """BAG... and --out."""
    parser.add_argument('bags', nargs='+', metavar='BAG', type=nonempty,
                        help='rosbag2 folders (or .mcap / .db3 files, or folders of bags: one row per bag)')
    parser.add_argument('--out', type=nonempty, default=None,
                        help='output folder (default: <first bag>_analysis next to it, or <first bag>_analyze_table '
                             'for many bags; must not exist)')
    add_overwrite(parser)
    parser.add_argument('--no-progress', action='store_true', help='no progress bar on stderr')
    parser.add_argument('--no-figures', action='store_true',
                        help='metrics.json only (no PNGs; several bags: no tracking comparison figure either)')
    add_table_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Analyze, write the outputs and print a summary (or one row per bag in many-bags mode)."""
    if wants_table(args, several=False):
        return run_table('analyze', args)
    from evarobot_lowlevel.analysis.report import analyze_bags, print_summary
    from evarobot_lowlevel.bag.reader import require_bag

    first = Path(args.bags[0])
    out = Path(args.out) if args.out else first.with_name(f'{first.name}_analysis')
    output = check_output(out, '--out', folder=True, overwrite=args.overwrite, inputs=args.bags)
    for bag in args.bags:
        require_bag(Path(bag))
    progress = not args.no_progress and sys.stderr.isatty()
    with replacing([output]):
        summary = analyze_bags(args.bags, out, progress=progress, figures=not args.no_figures)
        print_summary(summary, out)
        if len(args.bags) > 1 and not args.no_figures:
            _tracking_comparison(args.bags, out)
    return 0


def _tracking_comparison(bags: list[str], out: Path) -> None:
    """PI alone against adaptive feedforward (analysis/tracking_compare.py), added to metrics.json."""
    import json

    from evarobot_lowlevel.analysis.tracking_compare import compare_tracking
    from evarobot_lowlevel.analysis.report import labels_for

    result = compare_tracking(bags, labels_for([Path(b) for b in bags]), out)
    if result is None:
        return
    metrics_path = out / 'metrics.json'
    metrics = json.loads(metrics_path.read_text())
    metrics['tracking_pi_vs_adaptive'] = result
    metrics_path.write_text(json.dumps(metrics, indent=2, allow_nan=False))
    rows = ', '.join(f"{label} ({r['feedforward']}) {1e3 * r['tracking_rms_m']:.2f} mm"
                     for label, r in result['runs'].items())
    print(f'tracking RMS: {rows}; figure {out / result["figure"]}')
