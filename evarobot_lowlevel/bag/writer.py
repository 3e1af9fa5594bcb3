"""Write bags atomically: into a sibling temp folder, renamed into place only once complete."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from evarobot_lowlevel.bag import contract
from evarobot_lowlevel.errors import BagError
from evarobot_lowlevel.sim.log import SimLog

_PLUGINS = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


def storage_plugin(storage: str) -> StoragePlugin:
    """The rosbags storage plugin for 'mcap' or 'sqlite3'."""
    try:
        return _PLUGINS[storage]
    except KeyError:
        raise BagError(f'unknown storage {storage!r}; expected one of {", ".join(_PLUGINS)}') from None


@contextlib.contextmanager
def _no_interrupts() -> Iterator[None]:
    """Hold SIGINT/SIGTERM back (delivered after the block) so cleanup and rename run to the end."""
    held = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def partial_dir(path: Path) -> Path:
    """The temp folder a bag at `path` is written into by this process."""
    return path.with_name(f'{path.name}.partial-{os.getpid()}')


@contextlib.contextmanager
def atomic_bag(path: str | os.PathLike[str], storage: str = 'mcap') -> Iterator[Writer]:
    """An open rosbags Writer whose bag appears at `path` only if the block completes.

    On any exception (KeyboardInterrupt included) the temp folder is removed and the error re-raised.
    """
    path = Path(path)
    plugin = storage_plugin(storage)
    if path.exists():
        raise BagError(f'{path}: exists already, not overwriting')
    if not path.parent.is_dir():
        raise BagError(f'{path}: parent folder {path.parent} does not exist')
    tmp = partial_dir(path)
    try:
        tmp.mkdir()
        writer = Writer(tmp / path.name, version=contract.BAG_VERSION, storage_plugin=plugin)
        writer.open()
        try:
            yield writer
        except BaseException:
            with _no_interrupts():
                writer.abort()
            raise
        writer.close()
        with _no_interrupts():
            if path.exists():
                raise BagError(f'{path}: appeared while writing, not overwriting')
            os.rename(tmp / path.name, path)
    except OSError as err:
        raise BagError(f'{path}: cannot write bag: {err}') from None
    finally:
        with _no_interrupts():
            shutil.rmtree(tmp, ignore_errors=True)


def write_series(
    path: str | os.PathLike[str],
    series: Mapping[str, tuple[np.ndarray, Sequence[bytes] | np.ndarray]],
    storage: str = 'mcap',
    qos: Mapping[str, Sequence[object]] | None = None,
) -> None:
    """Write serialized messages (topic → (times in ns, messages)) in time order, atomically.

    Every topic must be a contract topic; `qos` gives offered QoS profiles per topic (default: the contract's).
    """
    order = [t.name for t in contract.TOPICS if t.name in series]
    order += [name for name in series if name not in contract.BY_NAME]
    parts: list[list[bytes] | Sequence[bytes]] = []
    times, topic_idx, row_idx = [], [], []
    for i, name in enumerate(order):
        t_ns, msgs = series[name]
        if isinstance(msgs, np.ndarray):  # (n, size) fixed-layout messages → one bytes object per row
            size = msgs.shape[1] if msgs.ndim == 2 else 0
            flat = msgs.tobytes()
            msgs = [flat[k * size:(k + 1) * size] for k in range(len(t_ns))]
        if len(msgs) != len(t_ns):
            raise BagError(f'{path}: {name} has {len(msgs)} messages for {len(t_ns)} times')
        parts.append(msgs)
        times.append(np.asarray(t_ns, np.int64))
        topic_idx.append(np.full(len(t_ns), i, np.intp))
        row_idx.append(np.arange(len(t_ns)))
    all_t = np.concatenate(times) if times else np.zeros(0, np.int64)
    all_topic = np.concatenate(topic_idx) if times else np.zeros(0, np.intp)
    all_row = np.concatenate(row_idx) if times else np.zeros(0, np.intp)
    sequence = np.lexsort((all_topic, all_t))
    ts = contract.typestore()
    with atomic_bag(path, storage) as writer:
        conns = []
        for name in order:
            topic = contract.BY_NAME.get(name)
            if topic is None:
                raise BagError(f'{path}: {name} is not a contract topic')
            offered = list((qos or {}).get(name) or [topic.qos])
            conns.append(writer.add_connection(name, topic.msgtype, typestore=ts, offered_qos_profiles=offered))
        write = writer.write
        sorted_t = all_t[sequence]
        # sqlite3 keeps everything in one transaction until close: commit every second of bag time so a
        # killed writer leaves a recoverable prefix (`evarobot recover`). MCAP chunks survive by themselves.
        dbcon = getattr(getattr(writer, 'storage', None), 'conn', None) if storage == 'sqlite3' else None
        if dbcon is not None and len(sorted_t):
            marks = np.arange(int(sorted_t[0]) + 1_000_000_000, int(sorted_t[-1]) + 1, 1_000_000_000)
            bounds = [0, *np.searchsorted(sorted_t, marks).tolist(), len(sorted_t)]
        else:
            bounds = [0, len(sorted_t)]
        t_list, c_list, r_list = sorted_t.tolist(), all_topic[sequence].tolist(), all_row[sequence].tolist()
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            for t, ci, ri in zip(t_list[lo:hi], c_list[lo:hi], r_list[lo:hi]):
                write(conns[ci], t, parts[ci][ri])
            if dbcon is not None:
                dbcon.commit()


def write_sim_bag(path: str | os.PathLike[str], log: SimLog, storage: str = 'mcap', *, fast: bool = True) -> None:
    """Write every contract topic of an offline run to a rosbag2 (v9) bag at `path`, atomically."""
    if fast:
        from evarobot_lowlevel.bag import sim_fast as encoder
    else:
        from evarobot_lowlevel.bag import sim_plain as encoder  # type: ignore[no-redef]
    write_series(path, encoder.encode(log), storage)
