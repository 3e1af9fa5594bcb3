"""ChunkedBagWriter: a live bag in one storage file, as `ros2 bag record` writes it, that survives SIGKILL.

mcap: `<name>_0.mcap` written by `McapWriter`, whose chunks (CRC-checked) are closed every 0.25 s of plant
(log) time and of wall time, so a SIGKILL loses at most the open chunk; `evarobot recover` reindexes the
file. sqlite3: `<name>_0.db3`, committed every 0.25 s of wall time. A new file is started only when
`max_duration_s` of bag time or `max_size_bytes` is reached (rosbag2's `--max-bag-duration`,
`--max-bag-size`). metadata.yaml lists the files from the start and is rewritten with the counts at every
split and at close.

Over 300 lines on purpose: the one writer class holds the split, flush and full-disk paths, which share
its open file, counts and metadata and must be read together to see that no path loses a message.
"""

from __future__ import annotations

import contextlib
import errno
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from rosbags.interfaces import Qos
from rosbags.rosbag2 import Writer

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.mcap_write import McapWriter, dump_qos_text
from evarobot_lowlevel.bag.metadata import FileStats, TopicMeta, write_metadata
from evarobot_lowlevel.bag.writer import storage_plugin
from evarobot_lowlevel.errors import BagError, DiskFullError

SUFFIX = {'mcap': '.mcap', 'sqlite3': '.db3'}
TopicSpec = tuple[str, str, Sequence[Qos]]  # name, msgtype, offered QoS profiles


def contract_topics(names: Sequence[str] | None = None) -> list[TopicSpec]:
    """Topic specs of the bag contract and the viewers' topics (all, or `names`)."""
    return [(t.name, t.msgtype, [t.qos]) for t in (*contract.TOPICS, *contract.VIEW_TOPICS)
            if names is None or t.name in names]


class _Sqlite:
    """One .db3 file through rosbags, committed whenever `flush` is called."""

    def __init__(self, folder: Path, typestore: object) -> None:
        self.writer = Writer(folder, version=contract.BAG_VERSION, storage_plugin=storage_plugin('sqlite3'))
        self.writer.open()
        self.typestore = typestore
        self.conns: dict[str, object] = {}

    def add(self, t: TopicMeta) -> None:
        self.conns[t.name] = self.writer.add_connection(t.name, t.msgtype, typestore=self.typestore,
                                                        offered_qos_profiles=t.qos)

    def write(self, topic: str, t_ns: int, data: bytes | memoryview) -> None:
        self.writer.write(self.conns[topic], t_ns, data)  # type: ignore[arg-type]

    def flush(self) -> None:
        conn = getattr(getattr(self.writer, 'storage', None), 'conn', None)
        if conn is not None:
            conn.commit()

    def close(self) -> None:
        self.writer.close()


class ChunkedBagWriter:
    """Bag writer for live recording: `open`, `write(topic, timestamp_ns, raw_cdr)`, `poll`, `close`."""

    def __init__(self, path: str | os.PathLike[str], storage: str = 'mcap', topics: Sequence[TopicSpec] = (),
                 *, chunk_s: float = 0.25, max_duration_s: float = 0.0, max_size_bytes: int = 0,
                 typestore: object | None = None, clock: Callable[[], float] = time.monotonic,
                 custom_data: dict[str, str] | None = None) -> None:
        """Configure; nothing touches the disk before `open`. 0 for max_duration_s/max_size_bytes: no split.

        custom_data: metadata.yaml's custom_data (string to string), e.g. the simulated robot's truth.
        """
        self.custom_data = dict(custom_data or {})
        self.path = Path(path)
        self.storage = storage
        storage_plugin(storage)
        self.chunk_s = chunk_s
        self.max_duration_ns = int(max_duration_s * 1e9)
        self.max_size_bytes = int(max_size_bytes)
        self._clock = clock
        self._typestore = typestore or contract.typestore()
        self._topics = {name: TopicMeta(name, msgtype, list(qos), self._hash(msgtype)) for name, msgtype, qos in topics}
        self._files: list[FileStats] = []
        self._mcap: McapWriter | None = None
        self._sqlite: _Sqlite | None = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._current: FileStats | None = None
        self._last_flush = 0.0
        self._is_open = False
        self.failed: BagError | None = None  # set when the disk filled up (or failed): nothing more is written
        self.hold_failure = False  # True: after a failure, writes are dropped (counted) instead of raising,
        self.dropped_after_failure = 0  # and the owner reads `failed` (a live recorder's callbacks must not raise)

    def _hash(self, msgtype: str) -> str:
        try:
            return self._typestore.hash_rihs01(msgtype)  # type: ignore[attr-defined]
        except Exception as err:  # noqa: BLE001 - any typestore failure means the type is unknown
            raise BagError(f'{self.path}: unknown message type {msgtype}: {err}') from None

    @classmethod
    def open_bag(cls, path: str | os.PathLike[str], storage: str, topics: Sequence[TopicSpec],
                 **kwargs: object) -> ChunkedBagWriter:
        """Create and open a writer in one call."""
        writer = cls(path, storage, topics, **kwargs)  # type: ignore[arg-type]
        writer.open()
        return writer

    @property
    def files(self) -> list[str]:
        """Storage files written so far (the open one included)."""
        return [f.name for f in self._files]

    @property
    def message_count(self) -> int:
        """Messages handed to the writer so far (all files)."""
        return sum(f.count for f in self._files)

    def _fail(self, err: OSError) -> BagError:
        """Stop writing after a failed write: the storage file is closed as it is (recoverable), and every
        later call raises the same one-line error."""
        if self.failed is None:
            if self._mcap is not None:
                self._mcap.abort()
                self._mcap = None
            if self._sqlite is not None:
                with contextlib.suppress(Exception):
                    self._sqlite.close()
                self._sqlite = None
            self._is_open = False
            kept = f'after {self.message_count} messages; what was written is kept (`evarobot recover` reads it)'
            if err.errno in (errno.ENOSPC, errno.EDQUOT):
                self.failed = DiskFullError(f'{self.path}: disk full: recording stopped {kept}')
            else:
                self.failed = BagError(f'{self.path}: cannot write: {err.strerror or err}: recording stopped {kept}')
        return self.failed

    def _blocked(self) -> bool:
        """After a failure: True (drop the call) when `hold_failure`, else raise the failure."""
        if self.failed is None:
            return False
        if not self.hold_failure:
            raise self.failed
        self.dropped_after_failure += 1
        return True

    @contextlib.contextmanager
    def _disk(self):  # noqa: ANN202 - a context manager
        """Turn an OSError of the disk into `_fail`; refuse every call after a failure."""
        if self.failed is not None:
            raise self.failed
        try:
            yield
        except OSError as err:
            failed = self._fail(err)
            if not self.hold_failure:
                raise failed from None

    def open(self) -> None:
        """Create the bag folder (refusing an existing path), the first storage file and metadata.yaml."""
        if self.path.exists():
            raise BagError(f'{self.path}: exists already, not overwriting')
        try:
            if self.storage == 'mcap':
                self.path.mkdir(parents=False)
        except OSError as err:
            raise BagError(f'{self.path}: cannot create bag: {err}') from None
        with self._disk():
            self._start_file()
        self._is_open = True

    def add_topic(self, name: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Declare another topic."""
        if name not in self._topics:
            self._topics[name] = TopicMeta(name, msgtype, list(qos), self._hash(msgtype))
            if self._current is not None:
                self._declare(self._topics[name])

    def _declare(self, t: TopicMeta) -> None:
        if self._sqlite is not None:
            self._sqlite.add(t)
            return
        assert self._mcap is not None
        sid = self._schemas.get(t.msgtype)
        if sid is None:
            msgdef, _ = self._typestore.generate_msgdef(t.msgtype, ros_version=2)  # type: ignore[attr-defined]
            sid = self._schemas[t.msgtype] = self._mcap.add_schema(t.msgtype, msgdef)
        self._channels[t.name] = self._mcap.add_channel(
            t.name, sid, {'offered_qos_profiles': dump_qos_text(t.qos), 'topic_type_hash': t.type_hash})

    def _start_file(self) -> None:
        index = len(self._files)
        stem = f'{self.path.name}_{index}'
        self._current = FileStats(stem + SUFFIX[self.storage])
        self._files.append(self._current)
        self._schemas, self._channels = {}, {}
        if self.storage == 'mcap':
            self._mcap = McapWriter(self.path / self._current.name, chunk_plant_s=self.chunk_s,
                                    chunk_wall_s=self.chunk_s, clock=self._clock)
            write_metadata(self.path, self.storage, list(self._topics.values()), self._files, self.custom_data)
        else:
            if index:
                raise BagError(f'{self.path}: sqlite3 bags are not split; use mcap with --max-bag-duration')
            self._sqlite = _Sqlite(self.path, self._typestore)
            self._current.name = f'{self.path.name}.db3'  # rosbags names the single file after the folder
        for t in self._topics.values():
            self._declare(t)
        self._last_flush = self._clock()

    def _finish_file(self) -> None:
        if self._mcap is not None:
            self._mcap.close()
            self._mcap = None
            write_metadata(self.path, self.storage, list(self._topics.values()), self._files, self.custom_data)
        if self._sqlite is not None:
            self._sqlite.close()
            self._sqlite = None
        self._current = None

    def _write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Record one serialized message."""
        if not self._is_open:
            raise BagError(f'{self.path}: bag is not open')
        current = self._current
        assert current is not None
        if topic not in self._topics:
            raise BagError(f'{self.path}: topic {topic} was not declared')
        t_ns = int(timestamp_ns)
        mcap = self._mcap
        if mcap is not None:
            if (self.max_duration_ns and current.count and t_ns - current.start_ns >= self.max_duration_ns) or \
                    (self.max_size_bytes and mcap.size_bytes >= self.max_size_bytes):
                self._finish_file()
                self._start_file()
                current, mcap = self._current, self._mcap
                assert current is not None and mcap is not None
            mcap.write(self._channels[topic], t_ns, data)
        else:
            assert self._sqlite is not None
            self._sqlite.write(topic, t_ns, data)
            if self._clock() - self._last_flush >= self.chunk_s:
                self._poll()
        current.add(topic, t_ns)

    def _write_batch(self, topics: Sequence[str], times_ns: Sequence[int], topic_index: Sequence[int],
                    messages: Sequence[Sequence[bytes | memoryview]], rows: Sequence[int]) -> None:
        """Record many messages: message i is `messages[topic_index[i]][rows[i]]` on `topics[topic_index[i]]`
        at `times_ns[i]`. As `write` one by one, with the bookkeeping done once (mcap, when no split is due)."""
        mcap, current = self._mcap, self._current
        if mcap is None or current is None or self.max_duration_ns or self.max_size_bytes or not self._is_open:
            for t, ci, ri in zip(times_ns, topic_index, rows):
                self._write(topics[ci], t, messages[ci][ri])
            return
        for name in topics:
            if name not in self._topics:
                raise BagError(f'{self.path}: topic {name} was not declared')
        channels = [self._channels[name] for name in topics]
        write = mcap.write
        for t, ci, ri in zip(times_ns, topic_index, rows):
            write(channels[ci], t, messages[ci][ri])
        if len(times_ns):
            counts = current.counts
            for ci, n in enumerate(np.bincount(np.asarray(topic_index), minlength=len(topics)).tolist()):
                if n:
                    counts[topics[ci]] = counts.get(topics[ci], 0) + n
            current.start_ns = min(current.start_ns, int(min(times_ns)))
            current.end_ns = max(current.end_ns, int(max(times_ns)))

    def _poll(self) -> None:
        """Close the open chunk (commit, for sqlite3) if it is due; call from a timer when messages may stop."""
        if self._mcap is not None:
            self._mcap.poll()
        elif self._sqlite is not None and self._clock() - self._last_flush >= self.chunk_s:
            self._sqlite.flush()
            self._last_flush = self._clock()

    def _flush(self) -> None:
        """Close the open chunk (commit, for sqlite3) now, whatever its age."""
        if self._mcap is not None:
            self._mcap.flush_chunk()
        elif self._sqlite is not None:
            self._sqlite.flush()
            self._last_flush = self._clock()

    def close(self) -> None:
        """Close the last file and write the final metadata.yaml (nothing after a failed write)."""
        if not self._is_open or self.failed is not None:
            return
        with self._disk():
            self._finish_file()
        self._is_open = False

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Record one serialized message."""
        if self._blocked():
            return
        with self._disk():
            self._write(topic, timestamp_ns, data)

    def write_batch(self, topics: Sequence[str], times_ns: Sequence[int], topic_index: Sequence[int],
                    messages: Sequence[Sequence[bytes | memoryview]], rows: Sequence[int]) -> None:
        """Record many messages (see `_write_batch`)."""
        if self._blocked():
            return
        with self._disk():
            self._write_batch(topics, times_ns, topic_index, messages, rows)

    def poll(self) -> None:
        """Close the open chunk (commit, for sqlite3) if it is due; call from a timer when messages may stop."""
        if self._blocked():
            return
        with self._disk():
            self._poll()

    def flush(self) -> None:
        """Close the open chunk (commit, for sqlite3) now, whatever its age."""
        if self._blocked():
            return
        with self._disk():
            self._flush()

    def __enter__(self) -> ChunkedBagWriter:
        """Open if needed."""
        if not self._is_open:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        """Close (also on errors, so everything written so far is kept)."""
        self.close()
