"""A bag's summary from its metadata (no message decoding), printed like `ros2 bag info`."""

from __future__ import annotations

import dataclasses
import datetime
from pathlib import Path

from evarobot_lowlevel.bag.mcap_bag import read_mcap
from evarobot_lowlevel.bag.reader import open_bag, require_bag, storage_of


@dataclasses.dataclass
class TopicSummary:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    serialization_format: str
    rate_hz: float | None


@dataclasses.dataclass
class BagSummary:
    """What `ros2 bag info` shows."""

    path: Path
    files: list[str]
    size_bytes: int
    storage: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicSummary]
    losses: list[str] = dataclasses.field(default_factory=list)

    @property
    def duration_s(self) -> float:
        """End minus start."""
        return (self.end_ns - self.start_ns) / 1e9


def _summarize_mcap(path: Path) -> BagSummary:
    """Summary counted from the storage files (every CRC checked), not from metadata.yaml."""
    bag = read_mcap(path, set())
    stamps = [t for topic in bag.topics.values() if topic.t_ns for t in (min(topic.t_ns), max(topic.t_ns))]
    start, end = (min(stamps), max(stamps)) if stamps else (0, 0)
    duration_s = (end - start) / 1e9
    topics = []
    for topic in bag.topics.values():
        count = len(topic.t_ns)
        rate = (count - 1) / duration_s if count > 1 and duration_s > 0 else None
        topics.append(TopicSummary(topic.name, topic.msgtype, count, 'cdr', rate))
    return BagSummary(path=path, files=[f.name for f in bag.files], size_bytes=sum(f.stat().st_size for f in bag.files),
                      storage='mcap', start_ns=start, end_ns=end, message_count=bag.message_count, topics=topics,
                      losses=bag.losses)


def summarize(path: str | Path) -> BagSummary:
    """Summary of the bag at `path` (BagError if it cannot be opened)."""
    path = Path(path)
    require_bag(path)
    if storage_of(path) == 'mcap':
        return _summarize_mcap(path)
    with open_bag(path) as reader:
        count = int(reader.message_count)
        start = int(reader.start_time) if count else 0
        end = int(reader.end_time) - 1 if count else 0  # rosbags: "after the latest message"
        duration_s = (end - start) / 1e9
        merged: dict[str, TopicSummary] = {}
        for conn in reader.connections:
            fmt = getattr(conn.ext, 'serialization_format', 'cdr')
            item = merged.setdefault(conn.topic, TopicSummary(conn.topic, conn.msgtype, 0, fmt, None))
            item.count += conn.msgcount
        for item in merged.values():
            item.rate_hz = (item.count - 1) / duration_s if item.count > 1 and duration_s > 0 else None
    files = [path] if path.is_file() else sorted(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
    return BagSummary(
        path=path, files=[f.name for f in files], size_bytes=sum(f.stat().st_size for f in files),
        storage=storage_of(path), start_ns=start, end_ns=end, message_count=count, topics=list(merged.values()))


def _size(num: float) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if num < 1024 or unit == 'GiB':
            return f'{num:.1f} {unit}'
        num /= 1024
    return f'{num:.1f} GiB'


def _when(t_ns: int) -> str:
    stamp = datetime.datetime.fromtimestamp(t_ns / 1e9, datetime.timezone.utc)
    return f'{stamp:%b %d %Y %H:%M:%S}.{t_ns % 1_000_000_000:09d} ({t_ns // 1_000_000_000}.{t_ns % 1_000_000_000:09d})'


def format_summary(s: BagSummary) -> str:
    """Text in the layout of `ros2 bag info`, with a rate column."""
    lines = [
        f'Files:             {", ".join(s.files)}',
        f'Bag size:          {_size(s.size_bytes)}',
        f'Storage id:        {s.storage}',
        f'Duration:          {s.duration_s:.9f}s',
        f'Start:             {_when(s.start_ns)}',
        f'End:               {_when(s.end_ns)}',
        f'Messages:          {s.message_count}',
        f'Topic information: {len(s.topics)} topics' if s.topics else 'Topic information: none',
    ]
    width = max((len(t.name) for t in s.topics), default=0)
    twidth = max((len(t.msgtype) for t in s.topics), default=0)
    for t in s.topics:
        rate = f'{t.rate_hz:9.2f} Hz' if t.rate_hz is not None else '        - Hz'
        lines.append(f'  Topic: {t.name:<{width}} | Type: {t.msgtype:<{twidth}} | Count: {t.count:>7} | '
                     f'Rate: {rate} | Serialization Format: {t.serialization_format}')
    lines += [f'Warning: {loss}' for loss in s.losses]
    return '\n'.join(lines)
