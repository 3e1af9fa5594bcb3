"""Dask for `evarobot study` and the many-bags tables: the client (an embedded LocalCluster or an existing
scheduler), the progress line on stderr, and Parquet files written beside and renamed.

Dask, distributed and pyarrow (the `study` extra) are imported only inside these functions.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from evarobot_lowlevel.errors import EvarobotError


def require_study_extra() -> None:
    """Dask, distributed and pyarrow must be importable (pip install 'evarobot_lowlevel[study]')."""
    for name in ('dask', 'distributed', 'pyarrow'):
        try:
            __import__(name)
        except ImportError:
            raise EvarobotError(f'{name} is not installed: pip install dask distributed pyarrow '
                                f'(the "study" extra)') from None


def local_workers(limit: int | None = None) -> int:
    """Worker processes of a default embedded cluster: one per core (at most `limit`)."""
    n = len(os.sched_getaffinity(0))
    return max(1, min(n, limit)) if limit else n


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A distributed.Client on `scheduler`, or on an embedded LocalCluster of `workers` processes."""
    import distributed

    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout=30)
        except (OSError, TimeoutError, ValueError) as err:
            raise EvarobotError(f'--scheduler {scheduler}: cannot connect ({str(err).splitlines()[0]})') from None
        try:
            yield client
        finally:
            client.close()
        return
    cluster = distributed.LocalCluster(n_workers=workers or local_workers(), threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40)
    try:
        client = distributed.Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


class Progress:
    """One progress line on stderr: rewritten in place on a terminal, at most one line a second otherwise."""

    def __init__(self, label: str, total: int, unit: str, stream: Any = None) -> None:
        """Start the clock; the line reads `label: [####....] done/total unit...`."""
        self.stream = stream or sys.stderr
        self.label, self.total, self.unit = label, total, unit
        self.start = time.perf_counter()
        self.last = 0.0
        self.shown: tuple[int, str] | None = None
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())

    def show(self, done: int, detail: str = '', final: bool = False) -> None:
        """Print the line, `detail` after the count (forced when `final`)."""
        now = time.perf_counter()
        if (not final and now - self.last < (0.2 if self.tty else 1.0)) or (final and not self.tty
                                                                                 and self.shown == (done, detail)):
            return
        self.last, self.shown = now, (done, detail)
        share = done / self.total if self.total else 1.0
        bar = '#' * int(20 * share) + '.' * (20 - int(20 * share))
        line = f'{self.label}: [{bar}] {done}/{self.total} {self.unit}{detail}, {now - self.start:.1f} s'
        self.stream.write(('\r' + line + ('\n' if final else '')) if self.tty else line + '\n')
        self.stream.flush()


def write_parquet(table: Any, path: Path) -> None:
    """Write a pyarrow table beside `path`, then rename it over (a killed run leaves no half file)."""
    import pyarrow.parquet as pq

    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def replace_file(path: Path, data: bytes) -> None:
    """Write `data` beside `path`, then rename it over."""
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    tmp.write_bytes(data)
    os.replace(tmp, path)
