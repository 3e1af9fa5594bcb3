"""Fixed-layout CDR (little endian) messages encoded and decoded in bulk with numpy.

A message type whose strings and sequence lengths are known in advance (frame ids, joint names,
two wheels) has every number at a fixed byte offset. `Layout` records those offsets as a numpy
structured dtype over the whole serialized message (4-byte encapsulation header included), so
N messages are one (N, size) uint8 array filled or read column by column.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

CDR_LE_HEADER = b'\x00\x01\x00\x00'
_HEADER_SIZE = 4
_KINDS = {'f8': 8, 'i4': 4, 'u4': 4, 'u1': 1}

Bytes2D = NDArray[np.uint8]


class Layout:
    """Byte layout of one fixed-size message: constant bytes plus numeric fields at fixed offsets."""

    def __init__(self, typename: str) -> None:
        """Start an empty layout for `typename` (e.g. 'sensor_msgs/msg/JointState')."""
        self.typename = typename
        self._payload = bytearray()
        self._const_mask = bytearray()  # 1 where the byte is a length, count or character
        self._fields: list[tuple[str, str, int, int | None]] = []  # name, kind, offset, count (None: scalar)
        self._dtype_memo: tuple[int, int, np.dtype] | None = None  # (fields, payload bytes, dtype) of dtype()

    # -- building ---------------------------------------------------------------------------
    def _align(self, size: int) -> None:
        pad = (-len(self._payload)) % size
        self._payload += b'\0' * pad
        self._const_mask += b'\0' * pad

    def _const(self, data: bytes) -> None:
        self._payload += data
        self._const_mask += b'\1' * len(data)

    def u32(self, value: int) -> Layout:
        """A constant uint32 (sequence count, string length or fixed integer field)."""
        self._align(4)
        self._const(int(value).to_bytes(4, 'little'))
        return self

    def field(self, name: str, kind: str = 'f8', count: int | None = None) -> Layout:
        """A numeric field filled per message: a scalar, or an array of `count` elements."""
        size = _KINDS[kind] * (1 if count is None else count)
        if size:
            self._align(_KINDS[kind])
        self._fields.append((name, kind, len(self._payload), count))
        self._payload += b'\0' * size
        self._const_mask += b'\0' * size
        return self

    def string(self, text: str) -> Layout:
        """A constant string (uint32 length including NUL, characters, NUL)."""
        data = text.encode() + b'\0'
        self.u32(len(data))
        self._const(data)
        return self

    def strings(self, texts: Sequence[str]) -> Layout:
        """A constant sequence of strings."""
        self.u32(len(texts))
        for text in texts:
            self.string(text)
        return self

    def f64_seq(self, name: str, count: int) -> Layout:
        """A float64 sequence of known length `count`."""
        self.u32(count)
        return self.field(name, 'f8', count)

    def time(self, name: str) -> Layout:
        """builtin_interfaces/Time as `<name>.sec` (int32) and `<name>.nanosec` (uint32)."""
        return self.field(f'{name}.sec', 'i4').field(f'{name}.nanosec', 'u4')

    def header(self, frame_id: str) -> Layout:
        """std_msgs/Header with a constant frame id."""
        return self.time('header.stamp').string(frame_id)

    def vector3(self, name: str) -> Layout:
        """geometry_msgs/Vector3 or Point as `<name>.x|y|z`."""
        for axis in 'xyz':
            self.field(f'{name}.{axis}')
        return self

    def quaternion(self, name: str) -> Layout:
        """geometry_msgs/Quaternion as `<name>.x|y|z|w`."""
        for axis in 'xyzw':
            self.field(f'{name}.{axis}')
        return self

    # -- using ------------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """Serialized size in bytes, header included."""
        return _HEADER_SIZE + len(self._payload)

    @property
    def names(self) -> list[str]:
        """Field names in layout order."""
        return [name for name, *_ in self._fields]

    def dtype(self) -> np.dtype:
        """Structured dtype spanning one whole message."""
        memo = self._dtype_memo
        if memo is not None and memo[0] == len(self._fields) and memo[1] == len(self._payload):
            return memo[2]
        formats = [f'<{kind}' if count is None else (f'<{kind}', (count,)) for _, kind, _, count in self._fields]
        dtype = np.dtype({
            'names': self.names,
            'formats': formats,
            'offsets': [_HEADER_SIZE + off for _, _, off, _ in self._fields],
            'itemsize': self.size,
        })
        self._dtype_memo = (len(self._fields), len(self._payload), dtype)
        return dtype

    def template(self) -> bytes:
        """One message with every field zero."""
        return CDR_LE_HEADER + bytes(self._payload)

    def encode(self, count: int, values: Mapping[str, ArrayLike]) -> Bytes2D:
        """`count` messages as a (count, size) uint8 array; `values` maps field names to arrays."""
        missing = set(self.names) - set(values)
        if missing:
            raise KeyError(f'{self.typename}: no values for {sorted(missing)}')
        buf = np.empty((count, self.size), np.uint8)
        buf[:] = np.frombuffer(self.template(), np.uint8)
        rec = buf.reshape(-1).view(self.dtype())
        for name, value in values.items():
            rec[name] = value
        return buf

    def matches(self, raw: Bytes2D) -> NDArray[np.bool_]:
        """Per message: little-endian CDR and every constant byte (lengths, names) as laid out."""
        if raw.ndim != 2 or raw.shape[1] < self.size:
            return np.zeros(len(raw), bool)
        tpl = np.frombuffer(self.template(), np.uint8)
        mask = np.concatenate([[True, True, False, False], np.frombuffer(self._const_mask, bool)])
        return np.all(raw[:, : self.size][:, mask] == tpl[mask], axis=1)

    def decode(self, raw: Bytes2D) -> np.ndarray:
        """Structured array (one record per message) over (N, >= size) raw bytes."""
        body = np.ascontiguousarray(raw[:, : self.size])
        return body.reshape(-1).view(self.dtype())


def stamp_fields(name: str, t_ns: NDArray[np.int64]) -> dict[str, NDArray[np.int64]]:
    """`<name>.sec` and `<name>.nanosec` columns for times in ns."""
    return {f'{name}.sec': t_ns // 1_000_000_000, f'{name}.nanosec': t_ns % 1_000_000_000}


def stamp_ns(rec: np.ndarray, name: str = 'header.stamp') -> NDArray[np.int64]:
    """Times in ns from decoded `<name>.sec|nanosec` columns."""
    return rec[f'{name}.sec'].astype(np.int64) * 1_000_000_000 + rec[f'{name}.nanosec'].astype(np.int64)


def stack(messages: Sequence[bytes | memoryview]) -> Bytes2D | None:
    """(N, L) uint8 array when every message has the same length L, else None."""
    if not messages:
        return np.zeros((0, 0), np.uint8)
    length = len(messages[0])
    if any(len(m) != length for m in messages):
        return None
    return np.frombuffer(b''.join(messages), np.uint8).reshape(len(messages), length)
