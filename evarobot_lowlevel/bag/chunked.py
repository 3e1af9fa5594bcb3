"""ChunkedBagWriter: a live recorder's bag that survives SIGKILL, losing at most the last `split_s` seconds.

Messages go to a storage file that is closed (complete, indexed) every `split_s` seconds of wall time and
moved into the bag folder as `<name>_<k>.mcap|db3`; metadata.yaml is then rewritten atomically to list
every closed file. A killed recorder therefore leaves a readable bag of all closed files; only the open
split (in a hidden `.split-<k>` folder) is lost, and `evarobot recover` removes it and salvages what it can.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import Writer

from evarobot_lowlevel.bag import contract
from evarobot_lowlevel.bag.metadata import FileStats, TopicMeta, write_metadata
from evarobot_lowlevel.bag.writer import storage_plugin
from evarobot_lowlevel.errors import BagError

SUFFIX = {'mcap': '.mcap', 'sqlite3': '.db3'}
TopicSpec = tuple[str, str, Sequence[Qos]]  # name, msgtype, offered QoS profiles


def contract_topics(names: Sequence[str] | None = None) -> list[TopicSpec]:
    """Topic specs of the bag contract (all, or `names`)."""
    return [(t.name, t.msgtype, [t.qos]) for t in contract.TOPICS if names is None or t.name in names]


class ChunkedBagWriter:
    """Bag writer for live recording: `open`, `write(topic, timestamp_ns, raw_cdr)`, `poll`, `close`."""

    def __init__(self, path: str | os.PathLike[str], storage: str = 'mcap', topics: Sequence[TopicSpec] = (),
                 *, split_s: float = 1.0, typestore: object | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """Configure; nothing touches the disk before `open`."""
        self.path = Path(path)
        self.storage = storage
        self._plugin = storage_plugin(storage)
        self.split_s = split_s
        self._clock = clock
        self._typestore = typestore or contract.typestore()
        self._topics = {name: TopicMeta(name, msgtype, list(qos), self._hash(msgtype)) for name, msgtype, qos in topics}
        self._files: list[FileStats] = []
        self._writer: Writer | None = None
        self._conns: dict[str, Connection] = {}
        self._current: FileStats | None = None
        self._opened_at = 0.0
        self._is_open = False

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

    def open(self) -> None:
        """Create the bag folder (refusing an existing path) and an empty metadata.yaml."""
        if self.path.exists():
            raise BagError(f'{self.path}: exists already, not overwriting')
        try:
            self.path.mkdir(parents=False)
            write_metadata(self.path, self.storage, list(self._topics.values()), [])
        except OSError as err:
            raise BagError(f'{self.path}: cannot create bag: {err}') from None
        self._is_open = True

    def add_topic(self, name: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Declare another topic (takes effect from the next split)."""
        if name not in self._topics:
            self._topics[name] = TopicMeta(name, msgtype, list(qos), self._hash(msgtype))

    def _start_split(self) -> None:
        index = len(self._files)
        stem = f'{self.path.name}_{index}'
        tmp = self.path / f'.split-{index}' / stem
        tmp.parent.mkdir()
        self._writer = Writer(tmp, version=contract.BAG_VERSION, storage_plugin=self._plugin)
        self._writer.open()
        self._conns = {t.name: self._writer.add_connection(t.name, t.msgtype, typestore=self._typestore,
                                                           offered_qos_profiles=t.qos)
                       for t in self._topics.values()}
        self._current = FileStats(stem + SUFFIX[self.storage])
        self._opened_at = self._clock()

    def _finish_split(self) -> None:
        writer, stats = self._writer, self._current
        if writer is None or stats is None:
            return
        self._writer, self._current = None, None
        writer.close()
        split_dir = writer.path.parent
        os.replace(writer.path / stats.name, self.path / stats.name)
        with open(self.path / stats.name, 'rb') as fh:
            os.fsync(fh.fileno())
        self._files.append(stats)
        write_metadata(self.path, self.storage, list(self._topics.values()), self._files)
        shutil.rmtree(split_dir, ignore_errors=True)

    def write(self, topic: str, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Record one serialized message; closes the current split first when it is `split_s` old."""
        if not self._is_open:
            raise BagError(f'{self.path}: bag is not open')
        if topic not in self._topics:
            raise BagError(f'{self.path}: topic {topic} was not declared')
        if self._writer is not None and self._clock() - self._opened_at >= self.split_s:
            self._finish_split()
        if self._writer is None or topic not in self._conns:
            self._finish_split()
            self._start_split()
        assert self._writer is not None and self._current is not None
        self._writer.write(self._conns[topic], int(timestamp_ns), data)
        self._current.add(topic, int(timestamp_ns))

    def poll(self) -> None:
        """Close the current split if it is due; call this from a timer when messages may stop."""
        if self._writer is not None and self._clock() - self._opened_at >= self.split_s:
            self._finish_split()

    def close(self) -> None:
        """Close the last split and write the final metadata.yaml."""
        if not self._is_open:
            return
        self._finish_split()
        write_metadata(self.path, self.storage, list(self._topics.values()), self._files)
        self._is_open = False

    def __enter__(self) -> ChunkedBagWriter:
        """Open if needed."""
        if not self._is_open:
            self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        """Close (also on errors, so everything written so far is kept)."""
        self.close()
