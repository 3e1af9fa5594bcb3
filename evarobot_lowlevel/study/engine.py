"""Run a study's chunks as Dask tasks (embedded LocalCluster or an existing scheduler), resumably.

Each finished chunk becomes one part file `parts/<hash>.parquet` in the output folder, written beside and
renamed by the client (workers need no shared file system). A rerun skips the chunks whose part exists.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from evarobot_lowlevel.cluster import Progress, dask_client, require_study_extra, write_parquet
from evarobot_lowlevel.errors import EvarobotError, ParameterError
from evarobot_lowlevel.study.chunks import Chunk, make_chunks, run_chunk, warm_kernels
from evarobot_lowlevel.study.spec import Study

MANIFEST = 'study.json'
PARTS = 'parts'
OURS = (MANIFEST, PARTS, 'results.parquet', 'summary.md')


def prepare_out(out: Path) -> Path:
    """The output folder: new, empty, or one a study wrote before (never a folder of other files)."""
    if out.exists() and not out.is_dir():
        raise EvarobotError(f'--out {out}: exists and is not a folder')
    if out.is_dir():
        others = [p.name for p in out.iterdir() if p.name not in OURS and not p.name.startswith('.')]
        if others or (any(out.iterdir()) and not (out / MANIFEST).exists()):
            raise EvarobotError(f'--out {out}: holds files no study wrote ({(others or ["no study.json"])[0]}): '
                                f'give a new or empty folder')
    else:
        if not out.parent.is_dir():
            raise EvarobotError(f'--out {out}: folder {out.parent} does not exist')
        try:
            out.mkdir()
        except OSError as err:
            raise EvarobotError(f'--out {out}: cannot create: {err.strerror or err}') from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise EvarobotError(f'--out {out}: not writable')
    (out / PARTS).mkdir(exist_ok=True)
    return out


def part_path(out: Path, chunk: Chunk) -> Path:
    """Where a chunk's part file lives."""
    return out / PARTS / f'{chunk.key}.parquet'


def write_part(out: Path, chunk: Chunk, rows: np.ndarray) -> None:
    """Write a chunk's rows beside its final name, then rename (a killed run leaves no half part)."""
    import pyarrow as pa

    columns = {'seed': pa.array(rows[:, 0].astype(np.int64))}
    for j in range(rows.shape[1] - 1):
        columns[f'm{j}'] = pa.array(rows[:, 1 + j])
    table = pa.table(columns).replace_schema_metadata({'evarobot.chunk': json.dumps(chunk.definition,
                                                                                      sort_keys=True)})
    write_parquet(table, part_path(out, chunk))


def read_part(out: Path, chunk: Chunk) -> np.ndarray | None:
    """A finished chunk's rows, or None when its part is missing or unreadable (then it is recomputed)."""
    import pyarrow.parquet as pq

    path = part_path(out, chunk)
    if not path.exists():
        return None
    try:
        table = pq.read_table(path)
    except Exception:  # noqa: BLE001 - a damaged part is recomputed, whatever pyarrow says about it
        return None
    names = ['seed'] + [f'm{j}' for j in range(len(chunk.definition['metrics']))]
    if table.column_names != names or table.num_rows != len(chunk.seeds):
        return None
    rows = np.column_stack([table.column(n).to_numpy().astype(np.float64) for n in names])
    if [int(s) for s in rows[:, 0]] != chunk.seeds:
        return None
    return rows


def run_study(study: Study, out: Path, *, scheduler: str | None = None, workers: int | None = None,
              chunk_size: int | None = None, progress: Callable[[int, int, int, bool], None] | None = None
              ) -> dict[str, Any]:
    """Run every chunk not finished before; write the parts, results.parquet and summary.md into `out`."""
    from evarobot_lowlevel.study.tables import write_results

    require_study_extra()
    out = prepare_out(out)
    chunks = make_chunks(study, chunk_size)
    (out / MANIFEST).write_text(json.dumps({'name': study.name, 'runs': study.runs, 'chunks': len(chunks),
                                            'parts': [c.key for c in chunks]}, indent=1) + '\n')
    results: dict[str, np.ndarray] = {}
    for chunk in chunks:
        rows = read_part(out, chunk)
        if rows is not None:
            results[chunk.key] = rows
    todo = [c for c in chunks if c.key not in results]
    skipped = len(chunks) - len(todo)
    runs_done = sum(len(r) for r in results.values())
    bar = Progress('study', study.runs, 'runs')
    show = progress or (lambda chunks_done, runs, skip, final: bar.show(
        runs, f', {chunks_done}/{len(chunks)} chunks ({skip} done before)', final))
    timing = {'chunks': len(chunks), 'skipped_chunks': skipped, 'computed_chunks': len(todo)}
    start = time.perf_counter()
    if todo:
        timing.update(_compute(todo, out, results, scheduler, workers, show, skipped, runs_done))
    timing['compute_s'] = time.perf_counter() - start
    show(len(chunks), study.runs, skipped, True)
    write_results(study, chunks, results, out)
    return timing


def _compute(todo: list[Chunk], out: Path, results: dict[str, np.ndarray], scheduler: str | None,
             workers: int | None, show: Callable[[int, int, int, bool], None], skipped: int, runs_done: int
             ) -> dict[str, Any]:
    """Submit the chunks to Dask; write each part as its result comes back."""
    import distributed

    warm_start = time.perf_counter()
    warm_kernels()  # workers on this machine then load the kernels from the numba cache
    timing: dict[str, Any] = {'warm_s': time.perf_counter() - warm_start}
    with dask_client(scheduler, workers) as client:
        timing['workers'] = len(client.scheduler_info().get('workers', {}))
        show(skipped, runs_done, skipped, False)
        by_key = {f'evarobot-chunk-{c.key}': c for c in todo}
        futures = [client.submit(run_chunk, c.definition, key=k, pure=False, retries=2)
                   for k, c in by_key.items()]
        done = skipped
        try:
            for future in distributed.as_completed(futures):
                chunk = by_key[future.key]
                try:
                    rows = future.result()
                except EvarobotError as err:
                    raise ParameterError(f'chunk {chunk.key}: {err}') from None
                except (distributed.client.FutureCancelledError, distributed.scheduler.KilledWorker) as err:
                    raise EvarobotError(f'chunk {chunk.key} failed on the cluster: {type(err).__name__}: '
                                        f'{str(err).splitlines()[0] if str(err) else ""}') from None
                write_part(out, chunk, rows)
                results[chunk.key] = rows
                future.release()
                done += 1
                runs_done += len(rows)
                show(done, runs_done, skipped, False)
        finally:
            for future in futures:
                future.cancel()
    return timing
