"""Read bags into numpy columns per topic; every rosbags failure becomes one BagError naming the file."""

from __future__ import annotations

import contextlib
import dataclasses
import sqlite3
import struct
import sys
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import TypesysError

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.interfaces.decode import decode_topic
from evarobot_lowlevel.errors import BagError

_ROSBAGS_ERRORS = (AnyReaderError, ReaderError, SerdeError, TypesysError, OSError, ValueError, KeyError, IndexError, TypeError,
                   struct.error, sqlite3.Error, AssertionError, EOFError, UnicodeDecodeError, OverflowError,
                   MemoryError)


@dataclasses.dataclass
class TopicData:
    """One topic: bag times (ns), decoded columns (numpy arrays, one row per message) and constants."""

    name: str
    msgtype: str
    t_ns: np.ndarray
    cols: dict[str, np.ndarray]
    meta: dict[str, object] = dataclasses.field(default_factory=dict)
    qos: list[object] = dataclasses.field(default_factory=list)  # offered QoS profiles (rosbags Qos)
    raw: list[bytes] | None = None  # serialized messages, for topics read with `raw_topics`

    @property
    def count(self) -> int:
        """Number of messages."""
        return len(self.t_ns)


@dataclasses.dataclass
class BagData:
    """What `read_bag` found: decoded contract topics plus what was absent."""

    path: Path
    storage: str
    topics: dict[str, TopicData]
    types: dict[str, str]  # every topic in the bag → its type
    counts: dict[str, int]  # every topic in the bag → its message count
    start_ns: int
    end_ns: int
    losses: list[str] = dataclasses.field(default_factory=list)  # one line per damaged or missing part

    def missing(self, names: Iterable[str] | None = None) -> list[str]:
        """Contract topics (or `names`) the bag lacks or holds no message on."""
        return [n for n in (names or contract.BY_NAME) if n not in self.topics or not self.topics[n].count]

    def get(self, name: str) -> TopicData | None:
        """The topic if present with at least one message."""
        data = self.topics.get(name)
        return data if data is not None and data.count else None


def describe(err: BaseException) -> str:
    """A one-line description of a reading error."""
    text = ' '.join(str(err).split()) or type(err).__name__
    return text[:300]


def require_bag(path: Path) -> None:
    """BagError unless `path` is a storage file or a folder with metadata.yaml."""
    if not path.exists():
        raise BagError(f'{path}: no such file or folder')
    if not path.is_dir() and not path.is_file():
        raise BagError(f'{path}: not a bag folder or .mcap/.db3 file (a device, pipe or socket)')
    if path.is_dir() and not (path / 'metadata.yaml').is_file():
        try:
            files = sorted(p.name for p in path.iterdir())
        except OSError as err:
            raise BagError(f'{path}: cannot list the folder: {err.strerror or err}') from None
        hint = ' (try `evarobot recover`)' if any(f.endswith(('.mcap', '.db3')) for f in files) else ''
        raise BagError(f'{path}: not a rosbag2 bag: no metadata.yaml{hint}')
    if path.is_file() and path.suffix not in ('.mcap', '.db3'):
        raise BagError(f'{path}: not a bag folder or .mcap/.db3 file')


@contextlib.contextmanager
def open_bag(path: str | Path) -> Iterator[AnyReader]:
    """An open AnyReader on `path`; failures (missing, truncated, not a bag) raise BagError."""
    path = Path(path)
    require_bag(path)
    try:
        reader = AnyReader([path], default_typestore=contract.typestore())
        reader.open()
    except _ROSBAGS_ERRORS as err:
        raise BagError(f'{path}: cannot open bag: {describe(err)}') from None
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def storage_of(path: Path) -> str:
    """'mcap' or 'sqlite3' from the bag's files."""
    files = [path] if path.is_file() else list(path.iterdir())
    if any(f.suffix == '.mcap' for f in files):
        return 'mcap'
    return 'sqlite3' if any(f.suffix == '.db3' for f in files) else 'unknown'


Progress = Callable[[int, int], None]


def progress_bar(label: str, *, stream=sys.stderr, width: int = 30) -> Progress:
    """A callback(done, total) drawing `label [#####     ]  45 %` on stderr."""
    state = {'last': -1}

    def update(done: int, total: int) -> None:
        pct = 100 * done // max(total, 1)
        if pct == state['last']:
            return
        state['last'] = pct
        fill = width * done // max(total, 1)
        stream.write(f'\r{label} [{"#" * fill}{" " * (width - fill)}] {pct:3d} %')
        if done >= total:
            stream.write('\n')
        stream.flush()

    return update


def read_bag(path: str | Path, topics: Iterable[str] | None = None, *, progress: Progress | None = None,
             raw_topics: Iterable[str] = ()) -> BagData:
    """Decode the contract topics (or `topics`) of a bag; other topics are only counted.

    Topics in `raw_topics` keep their serialized messages in `TopicData.raw`; those not also in `topics`
    are not decoded. MCAP bags are read with every CRC checked: damaged parts are skipped and listed in
    `BagData.losses`.
    """
    path = Path(path)
    keep_raw = set(raw_topics)
    decode = set(contract.BY_NAME if topics is None else topics)
    wanted = decode | keep_raw
    require_bag(path)
    if storage_of(path) == 'mcap':
        return _read_mcap_bag(path, decode, keep_raw, progress)
    return _read_rosbags(path, decode, keep_raw, wanted, progress)


def _decoded(path: Path, name: str, msgtype: str, t_ns: list[int], msgs: list, qos: list[object],
             decode: set[str], keep_raw: set[str], typestore: object) -> TopicData:
    kept = [bytes(m) for m in msgs] if name in keep_raw else None
    stamps = np.asarray(t_ns, np.int64)
    if name not in decode:
        return TopicData(name, msgtype, stamps, {}, {}, qos, kept)
    try:
        cols, meta = decode_topic(msgtype, msgs, typestore)
    except BagError as err:
        raise BagError(f'{path}: topic {name}: {err}') from None
    except _ROSBAGS_ERRORS as err:
        raise BagError(f'{path}: topic {name} ({msgtype}): cannot decode: {describe(err)}') from None
    return TopicData(name, msgtype, stamps, cols, meta, qos, kept)


def _check_types(path: Path, wanted: set[str], types: dict[str, str]) -> None:
    for name in sorted(wanted & set(types)):
        expected = contract.KNOWN.get(name)
        if expected is not None and types[name] != expected.msgtype:
            raise BagError(f'{path}: topic {name} has type {types[name]}, expected {expected.msgtype}')


def _read_mcap_bag(path: Path, decode: set[str], keep_raw: set[str], progress: Progress | None) -> BagData:
    from rosbags.rosbag2.metadata import parse_qos

    from evarobot_lowlevel.bag.mcap_bag import read_mcap

    wanted = decode | keep_raw
    bag = read_mcap(path, wanted)
    types = {name: t.msgtype for name, t in bag.topics.items()}
    _check_types(path, wanted, types)
    counts = {name: len(t.t_ns) for name, t in bag.topics.items()}
    typestore = contract.typestore()
    out: dict[str, TopicData] = {}
    total = max(1, len(wanted))
    for i, name in enumerate(sorted(wanted & set(types))):
        t = bag.topics[name]
        try:
            qos = parse_qos(t.qos_text) if t.qos_text else []
        except Exception:  # noqa: BLE001 - damaged QoS text only loses the QoS
            qos = []
        out[name] = _decoded(path, name, t.msgtype, t.t_ns, t.raw, qos, decode, keep_raw, typestore)
        if progress is not None:
            progress(i + 1, total)
    if progress is not None:
        progress(total, total)
    starts = [min(t.t_ns) for t in bag.topics.values() if t.t_ns]
    ends = [max(t.t_ns) for t in bag.topics.values() if t.t_ns]
    return BagData(path=path, storage='mcap', topics=out, types=types, counts=counts,
                   start_ns=min(starts, default=0), end_ns=max(ends, default=0), losses=bag.losses)


def _read_rosbags(path: Path, decode: set[str], keep_raw: set[str], wanted: set[str],
                  progress: Progress | None) -> BagData:
    with open_bag(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        qos: dict[str, list[object]] = {}
        for c in reader.connections:
            qos.setdefault(c.topic, list(getattr(c.ext, 'offered_qos_profiles', None) or []))
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        _check_types(path, wanted, types)
        conns = [c for c in reader.connections if c.topic in wanted]
        raw: dict[str, list[bytes]] = {c.topic: [] for c in conns}
        stamps: dict[str, list[int]] = {c.topic: [] for c in conns}
        total = sum(c.msgcount for c in conns)
        done = 0
        try:
            for conn, t_ns, data in reader.messages(connections=conns):
                raw[conn.topic].append(data)
                stamps[conn.topic].append(t_ns)
                done += 1
                if progress is not None and done % 4096 == 0:
                    progress(done, total)
        except _ROSBAGS_ERRORS as err:
            raise BagError(f'{path}: cannot read messages: {describe(err)}') from None
        if progress is not None:
            progress(total, total)
        out = {name: _decoded(path, name, types[name], stamps[name], msgs, qos[name], decode, keep_raw,
                              reader.typestore) for name, msgs in raw.items()}
        return BagData(path=path, storage=storage_of(path), topics=out, types=types, counts=counts,
                       start_ns=int(reader.start_time) if counts and sum(counts.values()) else 0,
                       end_ns=int(reader.end_time) - 1 if counts and sum(counts.values()) else 0)
