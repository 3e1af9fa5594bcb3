"""Many bags as Dask tasks, one task per bag; the table of one row per bag as Parquet and Markdown.

A bag that cannot be read or measured is a row with its one-line error. Rows come in the order of the
inputs, whatever order the tasks finish in, and a row depends only on its bag and the options.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from evarobot_lowlevel.cluster import Progress, dask_client, local_workers, replace_file, write_parquet
from evarobot_lowlevel.errors import EvarobotError
from evarobot_lowlevel.many_bags.analyze import ANALYZE_COLUMNS, analyze_row
from evarobot_lowlevel.many_bags.estimate import ESTIMATE_COLUMNS, EstimateOptions, estimate_row

TABLE = 'bags.parquet'
SUMMARY = 'summary.md'
BASE_COLUMNS = {'bag': 'string', 'error': 'string'}
_ROWS: dict[str, tuple[dict[str, str], Callable[[Path, Any], dict[str, Any]]]] = {
    'analyze': (ANALYZE_COLUMNS, lambda path, options: analyze_row(path)),
    'estimate': (ESTIMATE_COLUMNS, estimate_row),
}
# the Markdown summary's columns: (heading, column, format; '%' = share as per cent, 'mm' = metres as mm)
_SUMMARY = {
    'analyze': [('duration s', 'duration_s', '.4g'), ('payload kg', 'payload_kg', '.4g'),
                ('truth kg', 'payload_truth_kg', '.4g'), ('±95 % kg', 'payload_half_width_95_kg', '.3g'),
                ('J_t kg m²', 'inertia_kg_m2', '.4g'), ('d m', 'd_m', '.3g'),
                ('tracking RMS mm', 'tracking_rms_m', 'mm'), ('saturated', 'voltage_saturation_share', '%'),
                ('warnings', 'warnings', 'd')],
    'estimate': [('joint_states', 'joint_states', 'd'), ('estimator', 'estimator', 's'),
                 ('payload kg', 'payload_kg', '.4g'), ('±95 % kg', 'payload_half_width_95_kg', '.3g'),
                 ('J_t kg m²', 'inertia_kg_m2', '.4g'), ('d m', 'd_m', '.3g'), ('rejected', 'rejected', 'd'),
                 ('model mismatch', 'model_mismatch_flagged', 'b'), ('recorded kg', 'recorded_payload_kg', '.4g'),
                 ('warnings', 'warnings', 'd')],
}


def columns(kind: str) -> dict[str, str]:
    """Column -> Arrow type name of a command's table."""
    return {**BASE_COLUMNS, **_ROWS[kind][0]}


def _one_line(text: str) -> str:
    lines = [line for line in str(text).splitlines() if line.strip()]
    return lines[0].strip() if lines else 'failed without a message'


def bag_row(kind: str, path: str, shown: str, options: EstimateOptions | None) -> dict[str, Any]:
    """The row of the bag at `path` (absolute), named `shown`: its numbers, or its one-line error."""
    names, measure = _ROWS[kind]
    try:
        row, error = measure(Path(path), options), None
    except EvarobotError as err:
        row, error = {}, str(err)
    except Exception as err:  # noqa: BLE001 - a bag no check foresaw is its row's error, not the run's
        row, error = {}, f'{type(err).__name__}: {err}'
    if error is not None:
        error = _one_line(error).replace(path, shown)
    return {'bag': shown, 'error': error, **{name: row.get(name) for name in names}}


def import_for(kind: str) -> None:
    """Import the modules a row of `kind` needs (on a worker, before its first task)."""
    if kind == 'analyze':
        import evarobot_lowlevel.analysis.report  # noqa: F401
    else:
        import evarobot_lowlevel.model_check.report  # noqa: F401
        import evarobot_lowlevel.replay.checks  # noqa: F401
        import evarobot_lowlevel.replay.estimate  # noqa: F401


def error_row(kind: str, shown: str, error: str) -> dict[str, Any]:
    """A row that holds only an error."""
    return {'bag': shown, 'error': _one_line(error), **dict.fromkeys(_ROWS[kind][0])}


def run_rows(kind: str, bags: Sequence[str], options: EstimateOptions | None, *, in_process: bool,
             scheduler: str | None = None, workers: int | None = None, progress: Progress | None = None
             ) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every bag's row in input order; in this process, or one Dask task per bag. Also the timing."""
    absolute = [os.path.abspath(b) for b in bags]  # workers may run in another folder
    rows: list[dict[str, Any] | None] = [None] * len(bags)
    start = time.perf_counter()
    info: dict[str, Any] = {}

    def done(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        if progress is not None:
            progress.show(sum(r is not None for r in rows), _errors_detail(rows))

    if progress is not None:
        progress.show(0)
    if in_process:
        for i, (path, shown) in enumerate(zip(absolute, bags)):
            done(i, bag_row(kind, path, shown, options))
    else:
        info.update(_on_dask(kind, absolute, bags, options, scheduler, workers, done))
    final = [r for r in rows if r is not None]
    if progress is not None:
        progress.show(len(final), _errors_detail(final), final=True)
    info['compute_s'] = time.perf_counter() - start
    return final, info


def _errors_detail(rows: Sequence[dict[str, Any] | None]) -> str:
    errors = sum(1 for r in rows if r is not None and r['error'] is not None)
    return f' ({errors} unreadable)' if errors else ''


def _on_dask(kind: str, absolute: list[str], bags: Sequence[str], options: EstimateOptions | None,
             scheduler: str | None, workers: int | None, done: Callable[[int, dict[str, Any]], None]
             ) -> dict[str, Any]:
    """Submit one task per bag; hand each row to `done` as it comes back."""
    import distributed

    start = time.perf_counter()
    with dask_client(scheduler, workers or local_workers(len(bags))) as client:
        client.run(import_for, kind)  # every worker imports what a row needs before the first task
        info = {'workers': len(client.scheduler_info().get('workers', {})), 'start_s': time.perf_counter() - start}
        futures = [client.submit(bag_row, kind, path, shown, options, pure=False, retries=2)
                   for path, shown in zip(absolute, bags)]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for future in distributed.as_completed(futures):
                i = index[future.key]
                try:
                    row = future.result()
                except Exception as err:  # noqa: BLE001 - a lost worker or task is this bag's error
                    row = error_row(kind, bags[i], f'failed on the cluster: {type(err).__name__}: {err}')
                future.release()
                done(i, row)
        finally:
            for future in futures:
                future.cancel()
    return info


def arrow_table(kind: str, rows: Sequence[dict[str, Any]]):  # type: ignore[no-untyped-def]
    """The rows as a pyarrow table with the command's columns."""
    import pyarrow as pa

    _ARROW = {'string': pa.string, 'float64': pa.float64, 'int64': pa.int64, 'bool': pa.bool_}
    table = pa.table({name: pa.array([row[name] for row in rows], _ARROW[type_name]())
                      for name, type_name in columns(kind).items()})
    return table.replace_schema_metadata({'evarobot.command': kind})


def _cell(value: Any, spec: str) -> str:
    """One Markdown cell ('–' where there is no value)."""
    if value is None:
        return '–'
    if spec == 'mm':
        text = f'{1e3 * value:.3g}'
    elif spec == '%':
        text = f'{100 * value:.2f} %'
    elif spec == 'b':
        text = 'yes' if value else 'no'
    else:
        text = format(value, spec)
    return text.replace('|', '\\|')


def summary_markdown(kind: str, rows: Sequence[dict[str, Any]]) -> str:
    """One line per bag, in input order: the main numbers, and the error or unreliability."""
    errors = sum(1 for r in rows if r['error'] is not None)
    head = ['bag'] + [h for h, _, _ in _SUMMARY[kind]] + ['error or warning']
    lines = [f'# evarobot {kind}: {len(rows)} bags', '',
             f'{len(rows)} bags, {len(rows) - errors} read, {errors} unreadable; every column in {TABLE}.', '',
             '| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for row in rows:
        note = row['error'] or (f'unreliable: {row["unreliable"]}' if row.get('unreliable') else '')
        cells = [_cell(row['bag'], 's')] + [_cell(row[c], spec) for _, c, spec in _SUMMARY[kind]]
        lines.append('| ' + ' | '.join(cells + [_cell(note, 's') if note else '']) + ' |')
    return '\n'.join(lines) + '\n'


def write_table(kind: str, rows: Sequence[dict[str, Any]], out: Path) -> None:
    """`out`/bags.parquet and `out`/summary.md (each written beside and renamed; `out` made when missing)."""
    table, text = arrow_table(kind, rows), summary_markdown(kind, rows)
    out.mkdir(exist_ok=True)
    write_parquet(table, out / TABLE)
    replace_file(out / SUMMARY, text.encode())
