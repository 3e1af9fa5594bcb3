"""Read what survives of a truncated MCAP file: every complete record from the start, chunks included."""

from __future__ import annotations

import dataclasses
import struct
from collections.abc import Iterator
from pathlib import Path

MAGIC = b'\x89MCAP0\r\n'
OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_DATA_END, OP_FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02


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
class Salvage:
    """Schemas and channels seen so far, and how the scan ended."""

    schemas: dict[int, Schema] = dataclasses.field(default_factory=dict)
    channels: dict[int, Channel] = dataclasses.field(default_factory=dict)
    complete: bool = False  # reached the data end / footer record
    stopped_at: int = 0  # file offset after the last complete record
    problem: str = ''


def _string(buf: memoryview, pos: int) -> tuple[str, int]:
    (size,) = struct.unpack_from('<I', buf, pos)
    end = pos + 4 + size
    if end > len(buf):
        raise ValueError('string past record end')
    return bytes(buf[pos + 4:end]).decode(), end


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
    raise ValueError(f'unsupported chunk compression {kind!r}')


def _records(buf: memoryview, pos: int, end: int) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, body, offset after record) of complete records in buf[pos:end]."""
    while pos + 9 <= end:
        opcode = buf[pos]
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        body_end = pos + 9 + length
        if body_end > end:
            return
        yield opcode, buf[pos + 9:body_end], body_end
        pos = body_end


def _handle(state: Salvage, opcode: int, body: memoryview) -> tuple[int, int, bytes] | None:
    """Update schemas/channels; return (channel id, log time, data) for a message."""
    if opcode == OP_SCHEMA:
        (sid,) = struct.unpack_from('<H', body, 0)
        name, pos = _string(body, 2)
        encoding, pos = _string(body, pos)
        (size,) = struct.unpack_from('<I', body, pos)
        state.schemas[sid] = Schema(sid, name, encoding, bytes(body[pos + 4:pos + 4 + size]))
    elif opcode == OP_CHANNEL:
        cid, sid = struct.unpack_from('<HH', body, 0)
        topic, pos = _string(body, 4)
        enc, pos = _string(body, pos)
        (size,) = struct.unpack_from('<I', body, pos)
        meta, mpos, mend = {}, pos + 4, pos + 4 + size
        while mpos < mend:
            key, mpos = _string(body, mpos)
            meta[key], mpos = _string(body, mpos)
        state.channels[cid] = Channel(cid, sid, topic, enc, meta)
    elif opcode == OP_MESSAGE:
        cid, _seq, log_time = struct.unpack_from('<HIQ', body, 0)
        return cid, log_time, bytes(body[22:])
    return None


def salvage_messages(path: Path, state: Salvage) -> Iterator[tuple[int, int, bytes]]:
    """(channel id, log time ns, data) of every message in complete records; fills `state` as it goes."""
    data = memoryview(path.read_bytes())
    if bytes(data[:8]) != MAGIC:
        state.problem = 'not an MCAP file (bad magic)'
        return
    state.stopped_at = 8
    for opcode, body, after in _records(data, 8, len(data)):
        try:
            if opcode == OP_CHUNK:
                _start, _end, size, _crc = struct.unpack_from('<QQQI', body, 0)
                kind, pos = _string(body, 28)
                (clen,) = struct.unpack_from('<Q', body, pos)
                inner = memoryview(_decompress(kind, bytes(body[pos + 8:pos + 8 + clen]), size))
                for op, rec, _ in _records(inner, 0, len(inner)):
                    msg = _handle(state, op, rec)
                    if msg is not None:
                        yield msg
            elif opcode in (OP_DATA_END, OP_FOOTER):
                state.complete = True
                state.stopped_at = after
                return
            else:
                msg = _handle(state, opcode, body)
                if msg is not None:
                    yield msg
        except (ValueError, struct.error, UnicodeDecodeError) as err:
            state.problem = f'corrupt record at offset {state.stopped_at}: {err}'
            return
        state.stopped_at = after
    if state.stopped_at < len(data):
        state.problem = f'truncated after byte {state.stopped_at} of {len(data)}'
