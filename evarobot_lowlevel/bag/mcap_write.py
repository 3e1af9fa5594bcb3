"""A checksummed, crash-safe MCAP writer in the ros2 profile, as rosbag2's mcap storage writes it.

Every chunk carries the CRC-32 of its records, DataEnd the CRC of the whole data section and the footer
the CRC of the summary (schemas, channels, statistics, chunk indexes, summary offsets). A chunk is closed
and handed to the operating system (flushed) once it spans `chunk_plant_s` of log time, is
`chunk_wall_s` old in wall time, or holds `chunk_bytes`; so a SIGKILL loses only the open chunk, and
`evarobot recover` rebuilds the summary of what is on disk. Schemas and channels are written outside the
chunks, so a damaged chunk never hides the topics of the others.
"""

from __future__ import annotations

import errno
import os
import struct
import time
import zlib
from collections.abc import Callable
from io import StringIO
from pathlib import Path

from ruamel.yaml import YAML

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_SUMMARY_OFFSET, OP_DATA_END = 0x07, 0x08, 0x0B, 0x0E, 0x0F
_MSG = struct.Struct('<BQHIQQ')  # opcode, record length, channel id, sequence, log time, publish time
_U32, _U64 = struct.Struct('<I'), struct.Struct('<Q')
LIBRARY = 'evarobot_lowlevel'


def _str(text: str) -> bytes:
    raw = text.encode()
    return _U32.pack(len(raw)) + raw


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


def _str_map(items: dict[str, str]) -> bytes:
    body = b''.join(_str(k) + _str(v) for k, v in items.items())
    return _U32.pack(len(body)) + body


def dump_qos_text(qos: list[object]) -> str:
    """offered_qos_profiles as the YAML text rosbag2 puts in the channel metadata."""
    from rosbags.rosbag2.metadata import dump_qos_v9

    if not qos:
        return ''
    stream = StringIO()
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    yaml.dump(dump_qos_v9(list(qos)), stream)  # type: ignore[arg-type]
    return stream.getvalue().strip()


class McapWriter:
    """One .mcap file: `add_schema`, `add_channel`, `write`, `poll` (wall-time chunk closing), `close`."""

    def __init__(self, path: str | os.PathLike[str], *, chunk_plant_s: float = 0.25, chunk_wall_s: float = 0.25,
                 chunk_bytes: int = 4 << 20, clock: Callable[[], float] = time.monotonic) -> None:
        """Create `path` (must not exist) and write the magic and the header record."""
        self.path = Path(path)
        self._fh = open(self.path, 'xb', buffering=0)  # noqa: SIM115 - closed in close()
        self._crc = 0
        self._pos = 0
        self.chunk_plant_ns = int(chunk_plant_s * 1e9)
        self.chunk_wall_s = chunk_wall_s
        self.chunk_bytes = chunk_bytes
        self._clock = clock
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}
        self._start_ns, self._end_ns = 2**64 - 1, 0
        self._buf = bytearray()
        self._index: dict[int, list[int]] = {}
        self._c_start, self._c_end = 2**64 - 1, 0
        self._c_opened = 0.0
        self._seq = 0
        self.closed = False
        self._emit(MAGIC + _record(OP_HEADER, _str('ros2') + _str(LIBRARY)))

    @property
    def message_count(self) -> int:
        """Messages written so far (open chunk included)."""
        return sum(self._counts.values())

    @property
    def size_bytes(self) -> int:
        """Bytes on disk plus the open chunk."""
        return self._pos + len(self._buf)

    def _put(self, data: bytes | bytearray) -> None:
        """Write all of `data`; a short write (the disk filled up) raises ENOSPC."""
        done = self._fh.write(data)
        if done is not None and done != len(data):
            raise OSError(errno.ENOSPC, f'{os.strerror(errno.ENOSPC)} ({done} of {len(data)} bytes written)')

    def _emit(self, data: bytes | bytearray) -> None:
        self._put(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def add_schema(self, name: str, data: str, encoding: str = 'ros2msg') -> int:
        """A schema (message type and its definition); returns its id."""
        self.flush_chunk()
        sid = len(self._schemas) + 1
        raw = data.encode()
        rec = _record(OP_SCHEMA, struct.pack('<H', sid) + _str(name) + _str(encoding) + _U32.pack(len(raw)) + raw)
        self._schemas.append(rec)
        self._emit(rec)
        return sid

    def add_channel(self, topic: str, schema_id: int, metadata: dict[str, str], encoding: str = 'cdr') -> int:
        """A channel (topic) of schema `schema_id`; returns its id."""
        self.flush_chunk()
        cid = len(self._channels) + 1
        rec = _record(OP_CHANNEL, struct.pack('<HH', cid, schema_id) + _str(topic) + _str(encoding)
                      + _str_map(metadata))
        self._channels.append(rec)
        self._counts[cid] = 0
        self._emit(rec)
        return cid

    def write(self, channel_id: int, log_time_ns: int, data: bytes | memoryview) -> None:
        """Append one message to the open chunk; closes the chunk first when it is due."""
        buf = self._buf
        if buf and (log_time_ns - self._c_start >= self.chunk_plant_ns or len(buf) >= self.chunk_bytes
                    or self._clock() - self._c_opened >= self.chunk_wall_s):
            self.flush_chunk()
            buf = self._buf
        if not buf:
            self._c_opened = self._clock()
        if log_time_ns < self._c_start:
            self._c_start = log_time_ns
        if log_time_ns > self._c_end:
            self._c_end = log_time_ns
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time_ns, len(buf))
        buf += _MSG.pack(OP_MESSAGE, 22 + len(data), channel_id, self._seq, log_time_ns, log_time_ns)
        buf += data
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        self._counts[channel_id] += 1

    def poll(self) -> None:
        """Close the open chunk if it is `chunk_wall_s` old; call from a timer when messages may stop."""
        if self._buf and self._clock() - self._c_opened >= self.chunk_wall_s:
            self.flush_chunk()

    def flush_chunk(self) -> None:
        """Write the open chunk (with its CRC) and its message indexes, and hand them to the OS."""
        if not self._buf:
            return
        records = bytes(self._buf)
        head = struct.pack('<QQQI', self._c_start, self._c_end, len(records), zlib.crc32(records))
        chunk = _record(OP_CHUNK, head + _str('') + _U64.pack(len(records)) + records)
        chunk_start = self._pos
        indexes, offsets = [], {}
        pos = chunk_start + len(chunk)
        for cid, entries in self._index.items():
            body = struct.pack(f'<HI{len(entries)}Q', cid, 8 * len(entries), *entries)
            rec = _record(OP_MESSAGE_INDEX, body)
            offsets[cid] = pos
            pos += len(rec)
            indexes.append(rec)
        index_bytes = b''.join(indexes)
        self._emit(chunk + index_bytes)
        offset_map = b''.join(struct.pack('<HQ', cid, off) for cid, off in offsets.items())
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack(
            '<QQQQ', self._c_start, self._c_end, chunk_start, len(chunk)) + _U32.pack(len(offset_map)) + offset_map
            + _U64.pack(len(index_bytes)) + _str('') + struct.pack('<QQ', len(records), len(records))))
        self._start_ns = min(self._start_ns, self._c_start)
        self._end_ns = max(self._end_ns, self._c_end)
        self._buf = bytearray()
        self._index = {}
        self._c_start, self._c_end = 2**64 - 1, 0

    def close(self) -> None:
        """Last chunk, DataEnd with the data-section CRC, summary, summary offsets and footer (with CRC)."""
        if self.closed:
            return
        self.flush_chunk()
        self._emit(_record(OP_DATA_END, _U32.pack(self._crc)))
        summary_start = self._pos
        total = sum(self._counts.values())
        counts = b''.join(struct.pack('<HQ', cid, n) for cid, n in self._counts.items())
        start, end = (self._start_ns, self._end_ns) if total else (0, 0)
        stats = _record(OP_STATISTICS, struct.pack('<QHIIIIQQ', total, len(self._schemas), len(self._channels), 0, 0,
                                                   len(self._chunk_indexes), start, end)
                        + _U32.pack(len(counts)) + counts)
        groups = [(OP_SCHEMA, self._schemas), (OP_CHANNEL, self._channels), (OP_STATISTICS, [stats]),
                  (OP_CHUNK_INDEX, self._chunk_indexes)]
        summary = bytearray()
        offsets = bytearray()
        for opcode, recs in groups:
            if not recs:
                continue
            group = b''.join(recs)
            offsets += _record(OP_SUMMARY_OFFSET, struct.pack('<BQQ', opcode, summary_start + len(summary), len(group)))
            summary += group
        offset_start = summary_start + len(summary)
        tail = bytes(summary + offsets) + struct.pack('<BQQQ', OP_FOOTER, 20, summary_start, offset_start)
        footer_crc = zlib.crc32(tail)
        self._put(tail + _U32.pack(footer_crc) + MAGIC)
        os.fsync(self._fh.fileno())
        self._fh.close()
        self.closed = True

    def abort(self) -> None:
        """Close the file as it is (no summary), e.g. after an error."""
        if not self.closed:
            self.closed = True
            try:
                self._fh.close()
            except OSError:
                pass  # closing an unbuffered file on a full disk: what was written stays
