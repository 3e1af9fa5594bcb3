"""The ROS-free half of `evarobot play`: which topics, under which names, with which QoS, at which wall time.

The rclpy half (commands/play.py) only creates publishers from `PlayTopic`s and publishes the raw bytes
`Playback.events` hands it, when it says.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterator, Sequence
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosReliability

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.interfaces.cdr import stamp_fields
from evarobot_lowlevel.interfaces.layouts import clock as clock_layout
from evarobot_lowlevel.bag.reader import _ROSBAGS_ERRORS, describe, open_bag
from evarobot_lowlevel.errors import BagError

CLOCK_TOPIC = '/clock'


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """`a:=b` pairs → {'/a': '/b'} (names made absolute)."""
    out = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src.strip() or not dst.strip():
            raise BagError(f'--remap {item!r}: expected FROM:=TO')
        for name in (src.strip(), dst.strip()):
            if not _TOPIC.fullmatch(name) or '//' in name or name.endswith('/') and name != '/':
                raise BagError(f'--remap {item!r}: {name!r} is not a valid topic name')
        out[absolute(src.strip())] = absolute(dst.strip())
    return out


_TOPIC = re.compile(r'/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*')


def absolute(name: str) -> str:
    """Topic name with a leading slash."""
    return name if name.startswith('/') else '/' + name


@dataclasses.dataclass
class PlayTopic:
    """One topic to republish."""

    bag_name: str
    out_name: str
    msgtype: str
    qos: Qos | None  # None: the bag recorded no offered QoS (publisher uses the ROS default)
    count: int


def merged_qos(profiles: Sequence[Qos]) -> Qos | None:
    """The QoS to offer for a topic recorded with `profiles` (as rosbag2 adapts several publishers' offers).

    Reliable only if every recorded publisher was, transient local only if every one was; the first
    profile gives the rest, with the largest depth.
    """
    if not profiles:
        return None
    first = profiles[0]
    reliable = all(p.reliability == QosReliability.RELIABLE for p in profiles)
    latched = all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)
    return first._replace(
        depth=max(p.depth for p in profiles),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE)


@dataclasses.dataclass
class Event:
    """Publish `data` on topic index `topic` (or a /clock tick when `topic` is -1) at wall offset `wall_s`."""

    wall_s: float
    topic: int
    data: bytes
    bag_ns: int


def check_sound(path: Path) -> None:
    """BagError unless every MCAP file of the bag reads whole with every CRC right (a damaged file is
    played from `evarobot recover`'s copy, not guessed at)."""
    from evarobot_lowlevel.bag.mcap_read import Corrupt, scan

    files = [path] if path.is_file() else sorted(path.glob('*.mcap')) if path.is_dir() else []
    for file in files:
        if file.suffix != '.mcap':
            continue
        try:
            found = scan(file)
        except (Corrupt, OSError) as err:
            raise BagError(f'{path}: {file.name} cannot be read: {describe(err)}') from None
        if found.losses or not found.complete or not found.summary_ok:
            why = found.losses[0].line() if found.losses else 'its summary is damaged'
            raise BagError(f'{path}: {file.name} is damaged ({why}); run `evarobot recover {path}` first')


class Playback:
    """A bag opened for playing: its topics and a time-ordered event stream."""

    def __init__(self, path: str | Path, topics: Sequence[str] = (), remaps: dict[str, str] | None = None,
                 *, clock_hz: float = 100.0) -> None:
        """Select `topics` (all if empty); with `clock_hz` > 0 the recorded /clock is replaced by ticks."""
        self.path = Path(path)
        self.clock_hz = clock_hz
        remaps = remaps or {}
        check_sound(self.path)
        with open_bag(self.path) as reader:
            conns = list(reader.connections)
            self.start_ns = int(reader.start_time) if reader.message_count else 0
            self.end_ns = int(reader.end_time) - 1 if reader.message_count else 0
        by_topic: dict[str, list] = {}
        for conn in conns:
            by_topic.setdefault(conn.topic, []).append(conn)
        wanted = [absolute(t) for t in topics]
        unknown = [t for t in wanted if t not in by_topic]
        if unknown:
            raise BagError(f'{self.path}: no topic {", ".join(unknown)} in the bag (it has {", ".join(by_topic)})')
        names = wanted or list(by_topic)
        if clock_hz > 0:
            names = [n for n in names if n != CLOCK_TOPIC]  # ticks replace the recorded clock
        self.topics: list[PlayTopic] = []
        for name in names:
            group = by_topic[name]
            types = {c.msgtype for c in group}
            if len(types) > 1:
                raise BagError(f'{self.path}: topic {name} has several types: {", ".join(sorted(types))}')
            expected = contract.BY_NAME.get(name)
            if expected is not None and group[0].msgtype != expected.msgtype:
                raise BagError(f'{self.path}: topic {name} is declared as {group[0].msgtype}, the bag contract says '
                               f'{expected.msgtype}: not republishing it (select other topics with --topics)')
            profiles = [q for c in group for q in (getattr(c.ext, 'offered_qos_profiles', None) or [])]
            self.topics.append(PlayTopic(name, remaps.get(name, name), group[0].msgtype, merged_qos(profiles),
                                         sum(c.msgcount for c in group)))
        if not self.topics and clock_hz <= 0:
            raise BagError(f'{self.path}: nothing to play')
        outs = [t.out_name for t in self.topics] + ([CLOCK_TOPIC] if clock_hz > 0 else [])
        if len(set(outs)) != len(outs):
            raise BagError(f'{self.path}: two topics would be published as the same name: {outs}')

    def events(self, rate: float, start_offset_s: float = 0.0) -> Iterator[Event]:
        """One pass: messages from start + offset at wall offset (t - t0) / rate, and /clock ticks at clock_hz
        wall rate carrying the bag time of their instant (ticks come after messages due at the same time)."""
        t0 = self.start_ns + int(round(start_offset_s * 1e9))
        index = {t.bag_name: i for i, t in enumerate(self.topics)}
        tick = clock_layout()
        period = 1.0 / self.clock_hz if self.clock_hz > 0 else None
        k = 0  # next tick at k * period
        end_wall = (self.end_ns - t0) / 1e9 / rate

        def ticks_until(wall_s: float) -> Iterator[Event]:
            nonlocal k
            while period is not None and k * period < wall_s:
                bag_ns = t0 + int(round(k * period * rate * 1e9))
                yield Event(k * period, -1, tick.encode(1, stamp_fields('clock', bag_ns)).tobytes(), bag_ns)
                k += 1

        with open_bag(self.path) as reader:
            conns = [c for c in reader.connections if c.topic in index]
            try:
                for conn, t_ns, data in reader.messages(connections=conns, start=t0):
                    wall = (t_ns - t0) / 1e9 / rate
                    yield from ticks_until(wall)
                    yield Event(wall, index[conn.topic], bytes(data), t_ns)
            except _ROSBAGS_ERRORS as err:
                raise BagError(f'{self.path}: cannot read messages: {describe(err)}') from None
        yield from ticks_until(end_wall)
        if period is not None:  # a last tick at the bag's end
            yield Event(end_wall, -1, tick.encode(1, stamp_fields('clock', self.end_ns)).tobytes(), self.end_ns)
