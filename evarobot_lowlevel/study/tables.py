"""A study's outputs: results.parquet (one row per run) and summary.md (one row per case x payload)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evarobot_lowlevel.cluster import replace_file, write_parquet
from evarobot_lowlevel.study.chunks import Chunk
from evarobot_lowlevel.study.metrics import SUMMARIES, Metric
from evarobot_lowlevel.study.spec import Study


def results_table(study: Study, chunks: list[Chunk], results: dict[str, np.ndarray]):  # type: ignore[no-untyped-def]
    """The pyarrow table of every run in run order: run, case, payload_kg, seed, then the metrics."""
    import pyarrow as pa

    n_seeds, n_pay = len(study.seeds), len(study.payloads_kg)
    run, case, payload, seed, values = [], [], [], [], []
    for chunk in chunks:
        rows = results[chunk.key]
        first = (chunk.case_index * n_pay + chunk.payload_index) * n_seeds + chunk.seed_start
        run.extend(range(first, first + len(rows)))
        case.extend([study.cases[chunk.case_index].name] * len(rows))
        payload.extend([study.payloads_kg[chunk.payload_index]] * len(rows))
        seed.extend(int(s) for s in rows[:, 0])
        values.append(rows[:, 1:])
    matrix = np.vstack(values) if values else np.zeros((0, len(study.metrics)))
    columns = {'run': pa.array(run, pa.int64()), 'case': pa.array(case, pa.string()),
               'payload_kg': pa.array(payload, pa.float64()), 'seed': pa.array(seed, pa.int64())}
    for j, metric in enumerate(study.metrics):
        columns[metric.name] = pa.array(matrix[:, j], pa.float64())
    return pa.table(columns)


def _cell(metric: Metric, values: np.ndarray) -> str:
    """One summary cell: the metric's summaries joined with ' / '."""
    parts = []
    for name in metric.summary:
        value = SUMMARIES[name](values)
        parts.append(f'{int(value)}/{len(values)}' if name == 'count' else f'{value:.4g}')
    return ' / '.join(parts)


def summary_markdown(study: Study, table) -> str:  # type: ignore[no-untyped-def]
    """The summary table: one row per case x payload, one column per metric (its summaries named)."""
    cases = table.column('case').to_pylist()
    payloads = table.column('payload_kg').to_numpy()
    lines = [f'# {study.name}', '',
             f'{len(study.cases)} cases x {len(study.payloads_kg)} payloads x {len(study.seeds)} seeds '
             f'= {study.runs} runs of {study.duration_s:g} s; base: '
             + (', '.join(f'{k}={v}' for k, v in study.base.items()) or 'defaults'), '']
    head = ['case', 'payload kg', 'runs'] + [f'{m.name} ({" / ".join(m.summary)})' for m in study.metrics]
    lines.append('| ' + ' | '.join(head) + ' |')
    lines.append('|' + '---|' * len(head))
    case_arr = np.array(cases, dtype=object)
    for case in study.cases:
        for payload in study.payloads_kg:
            keep = (case_arr == case.name) & (payloads == payload)
            cells = [case.name, f'{payload:g}', str(int(np.sum(keep)))]
            cells += [_cell(m, table.column(m.name).to_numpy()[keep]) for m in study.metrics]
            lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def write_results(study: Study, chunks: list[Chunk], results: dict[str, np.ndarray], out: Path) -> None:
    """results.parquet and summary.md in `out` (each written beside and renamed)."""
    table = results_table(study, chunks, results)
    write_parquet(table, out / 'results.parquet')
    replace_file(out / 'summary.md', summary_markdown(study, table).encode())
