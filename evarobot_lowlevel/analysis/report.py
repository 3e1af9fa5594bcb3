"""`evarobot analyze`: metrics.json and figures from one or more bags."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

from evarobot_lowlevel.analysis.metrics import bag_metrics
from evarobot_lowlevel.replay.checks import check_bag
from evarobot_lowlevel.bag.reader import BagData, progress_bar, read_bag
from evarobot_lowlevel.errors import BagError

LONG_BAG_MESSAGES = 20_000  # show a progress bar above this many messages


def labels_for(paths: Sequence[Path]) -> list[str]:
    """Short distinct labels (bag folder names, numbered if repeated)."""
    names = [p.name or str(p) for p in paths]
    return [n if names.count(n) == 1 else f'{n}#{i}' for i, n in enumerate(names)]


def analyze_bags(bags: Sequence[str | Path], out: str | Path, *, progress: bool = True,
                 replace: bool = False, figures: bool = True) -> dict[str, object]:
    """Read every bag, write `out`/metrics.json and (unless not `figures`) the figures; returns the metrics.

    With `replace` an existing `out` is replaced once every bag has been read. Without figures matplotlib
    is never imported (the metrics alone take about half the time of a whole `analyze`).
    """
    paths = [Path(b) for b in bags]
    if not paths:
        raise BagError('no bag given')
    out = Path(out)
    read = [(path, label) for path, label in zip(paths, labels_for(paths))]
    bags_read = []
    for path, label in read:
        bar = progress_bar(f'reading {label}') if progress else None
        bags_read.append(read_bag(path, progress=bar))
    if replace and out.is_dir():
        import shutil

        shutil.rmtree(out, ignore_errors=True)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BagError(f'{out}: cannot create output folder: {err.strerror or err}') from None
    labels = labels_for(paths)
    results, all_series = [], []
    for (path, label), bag in zip(read, bags_read):
        metrics, series = measure_bag(path, bag, label)
        results.append(metrics)
        all_series.append(series)
    summary: dict[str, object] = {'bags': results}
    if figures:
        from evarobot_lowlevel.analysis.figures import bag_figures, comparison_figures

        for label, series, metrics in zip(labels, all_series, results):
            prefix = '' if len(paths) == 1 else f'{label}_'
            metrics['figures'] = [p.name for p in bag_figures(series, out, prefix)]
    else:
        for metrics in results:
            metrics['figures'] = []
    if len(paths) > 1:
        if figures:
            made = comparison_figures(labels, all_series, out)
            summary['comparison_figures'] = [p.name for p in made]
        summary['comparison'] = [_row(m) for m in results]
    try:
        with open(out / 'metrics.json', 'w', encoding='utf8') as fh:
            json.dump(summary, fh, indent=2, allow_nan=False)
    except OSError as err:
        raise BagError(f'{out / "metrics.json"}: cannot write: {err.strerror or err}') from None
    return summary


def measure_bag(path: Path, bag: BagData, label: str) -> tuple[dict[str, object], dict[str, object]]:
    """A bag's metrics (with its label, warnings, dropped messages and unreliability) and its series."""
    if not sum(bag.counts.values()):
        raise BagError(f'{path}: bag is empty (no messages)')
    if not bag.topics:
        raise BagError(f'{path}: none of the contract topics is present (topics: {", ".join(bag.types)})')
    checked = check_bag(bag)
    metrics, series = bag_metrics(bag)
    metrics['label'] = label
    metrics['warnings'] = checked.warnings
    metrics['dropped'] = checked.dropped
    metrics['unreliable'] = checked.unreliable
    return metrics, series


def _row(metrics: dict[str, object]) -> dict[str, object]:
    """One line of the comparison table."""
    est = metrics.get('estimates', {})
    payload = est.get('payload_kg', {}) if isinstance(est, dict) else {}
    track = metrics.get('tracking') or {}
    return {'label': metrics['label'], 'payload_final_kg': payload.get('final'), 'payload_truth_kg': payload.get('truth'),
            'payload_convergence_time_s': payload.get('convergence_time_s'),
            'tracking_rms_m': track.get('rms_m'), 'tracking_max_m': track.get('max_m')}


def _num(value: object, spec: str) -> str:
    """A number as `spec`, or 'n/a' where none could be computed."""
    return format(value, spec) if isinstance(value, (int, float)) else 'n/a'


def print_summary(summary: dict[str, object], out: Path, stream=None) -> None:
    """A few lines per bag: what was computed and what was missing (on `stream`, default stdout)."""
    stream = stream or sys.stdout
    for m in summary['bags']:  # type: ignore[union-attr]
        stream.write(f'{m["label"]}: {m["duration_s"]:.3f} s, {m["storage"]}\n')
        track = m.get('tracking')
        if track:
            stream.write(f'  tracking ({track["source"]}): rms {_num(track["rms_m"], ".4f")} m, '
                         f'max {_num(track["max_m"], ".4f")} m\n')
        for est in m['estimates'].values():
            truth = f', truth {est["truth"]:.4g}' if est.get('truth') is not None else ''
            conv = est.get('convergence_time_s')
            conv_txt = f', converged at {conv:.2f} s' if conv is not None else (', not converged' if truth else '')
            stream.write(f'  {est["name"]}: {_num(est["final"], ".4g")} {est["unit"]}{truth}{conv_txt}\n')
        if m.get('voltage'):
            stream.write(f'  voltage saturation: {100 * m["voltage"]["saturation_share"]:.2f} % of steps\n')
        for note in m['notes']:
            stream.write(f'  note: {note}\n')
        for warning in m.get('warnings', []):
            stream.write(f'  warning: {warning}\n')
        if m.get('unreliable'):
            stream.write(f'  warning: the estimator inputs of this bag are damaged or implausible: {"; ".join(m["unreliable"])}\n')
    stream.write(f'wrote {out / "metrics.json"} and {sum(len(m["figures"]) for m in summary["bags"])} figures\n')
