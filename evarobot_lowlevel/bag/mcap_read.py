"""Read an MCAP file that may be damaged: verify every CRC, skip what is bad, and account for every loss.

`scan` walks the records from the start. A chunk whose CRC (or size, or framing) is wrong is skipped; the
message index records that follow it say how many messages it held. Where the record framing itself is
broken, the scan resumes at the next chunk the summary lists, or else at the next offset that holds a
chunk whose header and CRC check out. A truncated file (a killed writer) keeps every complete chunk. The
summary (footer CRC checked) and its statistics serve to count what could not be located otherwise.

Over 300 lines on purpose: one scan over the record framing, whose parsers, resync and loss accounting
share the `Scan` state and are read together when a damaged file is diagnosed.
"""

from __future__ import annotations

import dataclasses
import gc
import struct
import zlib
from pathlib import Path

from evarobot_lowlevel.bag.mcap_write import (MAGIC, OP_CHANNEL, OP_CHUNK, OP_CHUNK_INDEX, OP_DATA_END, OP_FOOTER,
                                              OP_MESSAGE, OP_MESSAGE_INDEX, OP_SCHEMA, OP_STATISTICS)

KNOWN_OPS = frozenset(range(0x01, 0x10))
_HEAD = struct.Struct('<BQ')
_MSG = struct.Struct('<HIQQ')
NAMES = {OP_CHUNK: 'chunk', OP_SCHEMA: 'schema', OP_CHANNEL: 'channel', OP_MESSAGE: 'message'}


class Corrupt(ValueError):
    """A record's content is inconsistent."""


@dataclasses.dataclass
class Schema:
    """An MCAP schema: for ROS 2 the message type and its definition."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclasses.dataclass
class Channel:
    """An MCAP channel: a topic with its schema and metadata (offered_qos_profiles)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclasses.dataclass
class Loss:
    """Something skipped while reading: where, why, and how many messages it held (None: unknown)."""

    file: str
    offset: int
    what: str
    messages: int | None

    def line(self) -> str:
        """One line naming the file, the place and the messages lost."""
        lost = 'an unknown number of messages' if self.messages is None else f'{self.messages} messages'
        if self.messages == 0:
            lost = 'no messages'
        return f'{self.file}: {self.what} at byte {self.offset}: {lost} lost'


@dataclasses.dataclass
class Scan:
    """What a scan found: schemas, channels, messages (channel id, log time, data) and losses."""

    path: Path
    schemas: dict[int, Schema] = dataclasses.field(default_factory=dict)
    channels: dict[int, Channel] = dataclasses.field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = dataclasses.field(default_factory=list)
    losses: list[Loss] = dataclasses.field(default_factory=list)
    complete: bool = False  # reached DataEnd
    summary_ok: bool = False  # footer and summary present with a matching CRC
    expected: int | None = None  # message count the summary's statistics state

    def lose(self, offset: int, what: str, messages: int | None) -> None:
        """Record one loss."""
        self.losses.append(Loss(self.path.name, offset, what, messages))


def _string(buf: bytes, pos: int, end: int) -> tuple[str, int]:
    (size,) = struct.unpack_from('<I', buf, pos)
    stop = pos + 4 + size
    if stop > end:
        raise Corrupt('string past record end')
    return buf[pos + 4:stop].decode(), stop


def _schema(buf: bytes, pos: int, end: int) -> Schema:
    (sid,) = struct.unpack_from('<H', buf, pos)
    name, p = _string(buf, pos + 2, end)
    encoding, p = _string(buf, p, end)
    (size,) = struct.unpack_from('<I', buf, p)
    if p + 4 + size > end:
        raise Corrupt('schema data past record end')
    return Schema(sid, name, encoding, buf[p + 4:p + 4 + size])


def _channel(buf: bytes, pos: int, end: int) -> Channel:
    cid, sid = struct.unpack_from('<HH', buf, pos)
    topic, p = _string(buf, pos + 4, end)
    enc, p = _string(buf, p, end)
    (size,) = struct.unpack_from('<I', buf, p)
    meta, p, stop = {}, p + 4, p + 4 + size
    if stop > end:
        raise Corrupt('channel metadata past record end')
    while p < stop:
        key, p = _string(buf, p, stop)
        meta[key], p = _string(buf, p, stop)
    return Channel(cid, sid, topic, enc, meta)


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == '':
        return data
    if kind == 'zstd':
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[no-redef]
        return zstd.decompress(data)
    if kind == 'lz4':
        from lz4.frame import decompress  # type: ignore[import-untyped]
        return decompress(data)
    raise Corrupt(f'unsupported chunk compression {kind!r}')


def _chunk_records(buf: bytes, pos: int, end: int, *, check_crc: bool = True) -> bytes:
    """The verified, decompressed records of the chunk whose body is buf[pos:end]."""
    if end - pos < 36:
        raise Corrupt('chunk header too short')
    start_t, end_t, size, crc = struct.unpack_from('<QQQI', buf, pos)
    kind, p = _string(buf, pos + 28, end)
    (clen,) = struct.unpack_from('<Q', buf, p)
    if p + 8 + clen != end:
        raise Corrupt('chunk length fields disagree')
    if start_t > end_t or size > 1 << 34:
        raise Corrupt('chunk header fields out of range')
    try:
        raw = _decompress(kind, buf[p + 8:end], size)
    except Corrupt:
        raise
    except Exception as err:  # noqa: BLE001 - any decompressor failure means a damaged chunk
        raise Corrupt(f'cannot decompress: {err}') from None
    if len(raw) != size:
        raise Corrupt(f'size {len(raw)} instead of {size}')
    if check_crc and crc and zlib.crc32(raw) != crc:
        raise Corrupt('CRC mismatch')
    return raw


def _index_count(buf: bytes, pos: int) -> int | None:
    """Messages listed by the message index records starting at `pos` (None if there are none)."""
    total, seen, n = 0, False, len(buf)
    while pos + 9 <= n and buf[pos] == OP_MESSAGE_INDEX:
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        if pos + 9 + length > n or length < 6:
            break
        (size,) = struct.unpack_from('<I', buf, pos + 11)
        if size % 16 or size + 6 != length:
            break
        total += size // 16
        seen = True
        pos += 9 + length
    return total if seen else None


def _inner(scan: Scan, raw: bytes) -> list[tuple[int, int, bytes]]:
    """Messages of a verified chunk (schemas and channels inside it are registered)."""
    out, pos, n = [], 0, len(raw)
    unpack = _MSG.unpack_from
    while pos < n:
        if pos + 9 > n:
            raise Corrupt('record header past chunk end')
        op, length = _HEAD.unpack_from(raw, pos)
        end = pos + 9 + length
        if end > n:
            raise Corrupt('record past chunk end')
        if op == OP_MESSAGE:
            if length < 22:
                raise Corrupt('message record too short')
            cid, _seq, log_time, _pub = unpack(raw, pos + 9)
            out.append((cid, log_time, raw[pos + 31:end]))
        elif op == OP_SCHEMA:
            s = _schema(raw, pos + 9, end)
            scan.schemas.setdefault(s.id, s)
        elif op == OP_CHANNEL:
            c = _channel(raw, pos + 9, end)
            scan.channels.setdefault(c.id, c)
        elif op not in KNOWN_OPS:
            raise Corrupt(f'unknown opcode {op:#x} inside')
        pos = end
    return out


def _summary(scan: Scan, buf: bytes) -> list[tuple[int, int | None]]:
    """(chunk offset, message count or None) of the summary's chunk indexes; [] without a valid summary."""
    n = len(buf)
    foot = n - 8 - 29
    if foot < 8 or buf[n - 8:] != MAGIC or buf[foot] != OP_FOOTER:
        return []
    (length,) = struct.unpack_from('<Q', buf, foot + 1)
    s_start, o_start, crc = struct.unpack_from('<QQI', buf, foot + 9)
    if length != 20 or s_start == 0:
        return []
    if not 8 <= s_start <= foot or not (o_start == 0 or s_start <= o_start <= foot):
        scan.lose(foot, 'footer offsets out of range (summary ignored)', 0)
        return []
    if crc and zlib.crc32(buf[s_start:foot + 25]) != crc:
        scan.lose(s_start, 'summary CRC mismatch (summary ignored)', 0)
        return []
    chunks: list[tuple[int, int | None]] = []
    pos, stop = s_start, (o_start or foot)
    try:
        while pos + 9 <= stop:
            op, rlen = _HEAD.unpack_from(buf, pos)
            end = pos + 9 + rlen
            if end > stop:
                raise Corrupt('record past summary end')
            if op == OP_SCHEMA:
                s = _schema(buf, pos + 9, end)
                scan.schemas.setdefault(s.id, s)
            elif op == OP_CHANNEL:
                c = _channel(buf, pos + 9, end)
                scan.channels.setdefault(c.id, c)
            elif op == OP_STATISTICS:
                (scan.expected,) = struct.unpack_from('<Q', buf, pos + 9)
            elif op == OP_CHUNK_INDEX:
                (offset,) = struct.unpack_from('<Q', buf, pos + 9 + 16)
                chunk_end = offset + 9 + struct.unpack_from('<Q', buf, offset + 1)[0] if offset + 9 <= n else n
                chunks.append((offset, _index_count(buf, chunk_end) if chunk_end <= n else None))
            pos = end
    except (Corrupt, struct.error, UnicodeDecodeError) as err:
        scan.lose(pos, f'corrupt summary ({err}; summary ignored)', 0)
        scan.expected = None
        return []
    scan.summary_ok = True
    return chunks


def _plausible_chunk(buf: bytes, pos: int) -> bool:
    n = len(buf)
    if pos + 9 + 36 > n:
        return False
    (length,) = struct.unpack_from('<Q', buf, pos + 1)
    if pos + 9 + length > n:
        return False
    try:
        _chunk_records(buf, pos + 9, pos + 9 + length)
    except (Corrupt, struct.error, UnicodeDecodeError, MemoryError, OverflowError):
        return False
    return True


def _resync(buf: bytes, start: int, chunk_offsets: list[int]) -> int | None:
    """Offset of the next good chunk (or DataEnd) after `start`, None if there is none."""
    for off in chunk_offsets:
        if off >= start and _plausible_chunk(buf, off):
            return off
    pos = start
    while True:
        pos = buf.find(bytes([OP_CHUNK]), pos)
        if pos < 0:
            return None
        if _plausible_chunk(buf, pos):
            return pos
        pos += 1


def scan(path: Path, data: bytes | None = None) -> Scan:
    """Every readable message of the MCAP file at `path`, in file order, with every loss recorded."""
    enabled = gc.isenabled()
    gc.disable()  # hundreds of thousands of small tuples, none cyclic: collecting them only costs time
    try:
        return _scan(path, data)
    finally:
        if enabled:
            gc.enable()


def _scan(path: Path, data: bytes | None) -> Scan:
    buf = path.read_bytes() if data is None else data
    out = Scan(path)
    if len(buf) < 8 or buf[:8] != MAGIC:
        raise Corrupt('not an MCAP file (bad magic)' if len(buf) >= 8 else
                      'empty file: not an MCAP file' if not buf else f'not an MCAP file ({len(buf)} bytes)')
    indexed = _summary(out, buf)
    chunk_offsets = [off for off, _ in indexed]
    counts = dict(indexed)
    n, pos, msgs = len(buf), 8, out.messages
    while pos < n:
        if pos + 9 > n:
            out.lose(pos, f'file truncated inside a record header ({n - pos} bytes)', None)
            break
        op, length = _HEAD.unpack_from(buf, pos)
        end = pos + 9 + length
        if op not in KNOWN_OPS or end > n:
            truncated = op in KNOWN_OPS and end > n
            nxt = _resync(buf, pos + 1, chunk_offsets)
            known = [c for off, c in indexed if pos <= off < (nxt if nxt is not None else n)]
            lost = None if not known or None in known or truncated and not indexed else sum(known)  # type: ignore[arg-type]
            if truncated and nxt is None:
                what = f'file truncated inside a {NAMES.get(op, f"{op:#x}")} record ({n - pos} of {end - pos} bytes)'
            else:
                what = f'corrupt record header (opcode {op:#x}, length {length}); skipped {(nxt or n) - pos} bytes'
            out.lose(pos, what, lost)
            if nxt is None:
                break
            pos = nxt
            continue
        try:
            if op == OP_CHUNK:
                try:
                    msgs += _inner(out, _chunk_records(buf, pos + 9, end))
                except (Corrupt, struct.error, UnicodeDecodeError, MemoryError, OverflowError) as err:
                    lost = _index_count(buf, end)
                    out.lose(pos, f'bad chunk ({err})', lost if lost is not None else counts.get(pos))
            elif op == OP_MESSAGE:
                if length < 22:
                    raise Corrupt('message record too short')
                cid, _seq, log_time, _pub = _MSG.unpack_from(buf, pos + 9)
                msgs.append((cid, log_time, buf[pos + 31:end]))
            elif op == OP_SCHEMA:
                s = _schema(buf, pos + 9, end)
                out.schemas[s.id] = s
            elif op == OP_CHANNEL:
                c = _channel(buf, pos + 9, end)
                out.channels[c.id] = c
            elif op == OP_DATA_END:
                (crc,) = struct.unpack_from('<I', buf, pos + 9)
                if crc and zlib.crc32(buf[:pos]) != crc and not out.losses:
                    out.lose(pos, 'data section CRC mismatch outside the chunks', 0)
                out.complete = True
                break
            elif op == OP_FOOTER:
                break
        except (Corrupt, struct.error, UnicodeDecodeError) as err:
            out.lose(pos, f'corrupt {NAMES.get(op, "record")} record ({err})', 1 if op == OP_MESSAGE else 0)
        pos = end
    if not out.complete and not any('truncated' in loss.what for loss in out.losses):
        out.lose(pos, 'file ends without a DataEnd record (truncated, or its writer was killed): whatever '
                      'followed is not in the file', None)
    return out
