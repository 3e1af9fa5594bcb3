"""Write bags atomically: into a sibling temp folder, renamed into place only once complete."""

from __future__ import annotations

import contextlib
import gc
import os
import shutil
import signal
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.errors import BagError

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


def check_new_bag_path(path: Path) -> None:
    """BagError unless a bag can be made at `path`: nothing there yet, and its parent folder exists."""
    if path.exists():
        raise BagError(f'{path}: exists already, not overwriting')
    if not path.parent.is_dir():
        raise BagError(f'{path}: parent folder {path.parent} does not exist')


def move_into_place(inner: Path, path: Path, tmp: Path) -> None:
    """Rename the finished bag folder `inner` to `path` (never over something new there), drop `tmp`."""
    with _no_interrupts():
        if path.exists():
            raise BagError(f'{path}: appeared while writing, not overwriting')
        os.rename(inner, path)
        shutil.rmtree(tmp, ignore_errors=True)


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
    check_new_bag_path(path)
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

    Every topic must be a contract topic (or a live one: contract.LIVE_TOPICS); `qos` gives offered QoS profiles per topic (default: the contract's).
    """
    order, parts, t_list, c_list, r_list = time_order(series, path)
    sorted_t = np.asarray(t_list, np.int64)
    offered = {name: list((qos or {}).get(name) or [contract.KNOWN[name].qos]) for name in order}
    if storage == 'mcap':
        enabled = gc.isenabled()
        gc.disable()  # no cycles among the messages; collections during the write only cost time
        try:
            _write_mcap(Path(path), order, offered, parts, t_list, c_list, r_list)
        finally:
            if enabled:
                gc.enable()
        return
    ts = contract.typestore()
    with atomic_bag(path, storage) as writer:
        conns = [writer.add_connection(name, contract.KNOWN[name].msgtype, typestore=ts,
                                       offered_qos_profiles=offered[name]) for name in order]
        write = writer.write
        # sqlite3 keeps everything in one transaction until close: commit every 0.25 s of bag time so a
        # killed writer leaves a recoverable prefix (`evarobot recover`).
        dbcon = getattr(getattr(writer, 'storage', None), 'conn', None)
        if dbcon is not None and len(sorted_t):
            marks = np.arange(int(sorted_t[0]) + 250_000_000, int(sorted_t[-1]) + 1, 250_000_000)
            bounds = [0, *np.searchsorted(sorted_t, marks).tolist(), len(sorted_t)]
        else:
            bounds = [0, len(sorted_t)]
        for lo, hi in zip(bounds[:-1], bounds[1:]):
            for t, ci, ri in zip(t_list[lo:hi], c_list[lo:hi], r_list[lo:hi]):
                write(conns[ci], t, parts[ci][ri])
            if dbcon is not None:
                dbcon.commit()


def time_order(series: Mapping[str, tuple[np.ndarray, Sequence[bytes] | np.ndarray]],
               path: str | os.PathLike[str] = 'bag') -> tuple[list[str], list, list[int], list[int], list[int]]:
    """Topics (contract order, then the rest), their messages, and per message in (time, topic) order its
    time, topic index and row. (n, size) uint8 arrays are split into one bytes object per row."""
    order = [t.name for t in (*contract.TOPICS, *contract.LIVE_TOPICS, *contract.VIEW_TOPICS) if t.name in series]
    order += [name for name in series if name not in contract.KNOWN]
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
    for name in order:
        if name not in contract.KNOWN:
            raise BagError(f'{path}: {name} is not a contract topic')
    return order, parts, all_t[sequence].tolist(), all_topic[sequence].tolist(), all_row[sequence].tolist()


def _write_mcap(path: Path, order: list[str], offered: dict[str, list[object]], parts: list,
                t_list: list[int], c_list: list[int], r_list: list[int]) -> None:
    """One checksummed .mcap in `path.partial-<pid>/<name>/`, chunks flushed every 0.25 s, renamed at the end.

    A killed writer leaves the partial folder with metadata.yaml and every closed chunk: `evarobot recover`.
    """
    from evarobot_lowlevel.bag.mcap_write import McapWriter, dump_qos_text
    from evarobot_lowlevel.bag.metadata import FileStats, TopicMeta, write_metadata

    if path.exists():
        raise BagError(f'{path}: exists already, not overwriting')
    if not path.parent.is_dir():
        raise BagError(f'{path}: parent folder {path.parent} does not exist')
    ts = contract.typestore()
    tmp = partial_dir(path)
    inner = tmp / path.name
    name = f'{path.name}_0.mcap'
    topics = [TopicMeta(t, contract.KNOWN[t].msgtype, offered[t], ts.hash_rihs01(contract.KNOWN[t].msgtype))
              for t in order]
    writer = None
    try:
        inner.mkdir(parents=True)
        write_metadata(inner, 'mcap', topics, [FileStats(name)])
        writer = McapWriter(inner / name)
        schemas: dict[str, int] = {}
        channels = []
        for t in topics:
            if t.msgtype not in schemas:
                schemas[t.msgtype] = writer.add_schema(t.msgtype, ts.generate_msgdef(t.msgtype, ros_version=2)[0])
            channels.append(writer.add_channel(t.name, schemas[t.msgtype], {
                'offered_qos_profiles': dump_qos_text(t.qos), 'topic_type_hash': t.type_hash}))
        write = writer.write
        for t, ci, ri in zip(t_list, c_list, r_list):
            write(channels[ci], t, parts[ci][ri])
        writer.close()
        stats = FileStats(name, min(t_list, default=2**63 - 1), max(t_list, default=0),
                          {t.name: n for t, n in zip(topics, np.bincount(c_list, minlength=len(topics)).tolist())})
        write_metadata(inner, 'mcap', topics, [stats])
        move_into_place(inner, path, tmp)
    except OSError as err:
        if writer is not None:
            writer.abort()
        shutil.rmtree(tmp, ignore_errors=True)
        raise BagError(f'{path}: cannot write bag: {err}') from None
    except BaseException:
        if writer is not None:
            writer.abort()
        with _no_interrupts():
            shutil.rmtree(tmp, ignore_errors=True)
        raise
