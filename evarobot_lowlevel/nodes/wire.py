"""Fast path of the every-step topics: serialized CDR in and out, without rclpy message objects.

At 1 kHz and above, building and tearing down rclpy message objects (JointState with its Header and
Time, TwistStamped with two Vector3s, ...) costs more than the control law. The every-step messages of
this graph have fixed layouts (known frame ids, joint names and lengths: `interfaces.layouts`), so:

* `Encoder` fills a preallocated copy of the layout's template with `struct.pack_into` and publishes
  the bytes (`Publisher.publish(bytes)` is rclpy's raw publish). Subscribers see ordinary messages.
* `Decoder` reads a raw subscription's bytes at the layout's offsets when the message has that layout
  (same length and the same constant bytes: frame id, names, counts); any other message of the type
  (another publisher, other joint names or lengths, big-endian CDR) is deserialized by rclpy and read
  field by field, so the fast path never changes what a node accepts.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from typing import Any

from rclpy.serialization import deserialize_message

from evarobot_lowlevel.interfaces import layouts
from evarobot_lowlevel.interfaces.cdr import Layout

_CODES = {'<f8': 'd', '<i4': 'i', '<u4': 'I'}


def _field_codes(layout: Layout, names: Sequence[str]) -> list[tuple[int, str]]:
    """(offset, struct code) of each named field (arrays expand to their elements)."""
    fields = layout.dtype().fields
    out = []
    for name in names:
        dt, offset = fields[name][0], fields[name][1]
        if dt.subdtype is not None:
            base, shape = dt.subdtype
            out.extend((offset + i * base.itemsize, _CODES[base.str]) for i in range(shape[0]))
        else:
            out.append((offset, _CODES[dt.str]))
    return out


def _struct(codes: list[tuple[int, str]]) -> tuple[int, struct.Struct]:
    """One Struct over consecutive fields (they must be contiguous in the layout)."""
    start = codes[0][0]
    pos, fmt = start, '<'
    for offset, code in codes:
        if offset != pos:
            raise ValueError('fields are not contiguous')
        fmt += code
        pos += struct.calcsize('<' + code)
    return start, struct.Struct(fmt)


class Encoder:
    """Serialize one fixed-layout message type: `encode(*values)` -> bytes, values in `groups` order."""

    def __init__(self, layout: Layout, groups: Sequence[Sequence[str]]) -> None:
        """`groups`: runs of contiguous fields (e.g. stamp, then position, velocity, effort)."""
        self.buf = bytearray(layout.template())
        self.parts = [_struct(_field_codes(layout, g)) for g in groups]
        self.counts = [len(s.format) - 1 for _, s in self.parts]

    def encode(self, *values: float) -> bytes:
        """The serialized message with `values` filled in."""
        buf, i = self.buf, 0
        for (offset, st), n in zip(self.parts, self.counts):
            st.pack_into(buf, offset, *values[i:i + n])
            i += n
        return bytes(buf)


def raw_publisher(publisher) -> Callable[[bytes], None]:
    """`publisher.publish(raw)` for serialized bytes, without rclpy's per-call type checks (the every-step
    topics publish several messages a step)."""
    handle = publisher.handle
    if not hasattr(handle, 'publish_raw'):  # another rclpy: the public way
        return publisher.publish

    def publish(raw: bytes) -> None:
        with handle:
            handle.publish_raw(raw)
    return publish


class Decoder:
    """Read field groups from a raw message: the fast layout, or rclpy deserialization as fallback."""

    def __init__(self, layout: Layout, msg_cls: type, groups: Sequence[Sequence[str]],
                 slow: Callable[[Any], tuple | None]) -> None:
        """`groups`: runs of contiguous fields; `slow(msg)` extracts the same tuple from a deserialized
        message (None = reject)."""
        self.size = layout.size
        self.parts = [_struct(_field_codes(layout, g)) for g in groups]
        tpl = layout.template()
        # Constant bytes (lengths, counts, characters; not padding, which serializers leave undefined)
        # as (start, end) runs, plus the encapsulation's CDR kind (little endian).
        mask = b'\1\1\0\0' + bytes(layout._const_mask)  # noqa: SLF001 - interfaces.cdr keeps it private
        runs, i = [(0, 2)], 0
        while i < len(mask):
            if mask[i]:
                j = i
                while j < len(mask) and mask[j]:
                    j += 1
                if i >= 4:
                    runs.append((i, j))
                i = j
            else:
                i += 1
        self.runs = [(a, b, tpl[a:b]) for a, b in runs]
        self.msg_cls = msg_cls
        self.slow = slow
        self.fallbacks = 0

    def decode(self, raw: bytes) -> tuple | None:
        """The field values (a stamp as sec, nanosec ints), or None when the message is unusable."""
        if len(raw) == self.size:
            for a, b, c in self.runs:  # a plain loop: a generator in all() costs more at 1 kHz
                if raw[a:b] != c:
                    break
            else:
                out: tuple = ()
                for offset, st in self.parts:
                    out += st.unpack_from(raw, offset)
                return out
        self.fallbacks += 1
        return self.slow(deserialize_message(raw, self.msg_cls))


# ---- the graph's every-step messages ------------------------------------------------------------------
def joint_state_layout(names: Sequence[str]) -> Layout:
    """joint_states as the plant publishes it: frame id '', two joints, position, velocity, effort."""
    return layouts.joint_state('', names, 2, 2, 2)


def joint_state_encoder(names: Sequence[str]) -> Encoder:
    """encode(sec, nanosec, pos_l, pos_r, vel_l, vel_r, eff_l, eff_r)."""
    return Encoder(joint_state_layout(names), [('header.stamp.sec', 'header.stamp.nanosec'), ('position',),
                                               ('velocity',), ('effort',)])


def _js_slow(msg) -> tuple | None:
    if len(msg.velocity) < 2:
        return None
    eff = tuple(msg.effort[:2]) if len(msg.effort) >= 2 else (math.nan, math.nan)
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.velocity[0], msg.velocity[1], *eff)


def joint_state_decoder(names: Sequence[str]) -> Decoder:
    """decode -> (sec, nanosec, vel_l, vel_r, eff_l, eff_r); effort NaN when absent; None: no velocities."""
    from sensor_msgs.msg import JointState

    return Decoder(joint_state_layout(names), JointState,
                   [('header.stamp.sec', 'header.stamp.nanosec'), ('velocity',), ('effort',)], _js_slow)


def twist_stamped_encoder(frame_id: str) -> Encoder:
    """encode(sec, nanosec, linear.x, linear.y, linear.z, angular.x, angular.y, angular.z)."""
    return Encoder(layouts.twist_stamped(frame_id), [('header.stamp.sec', 'header.stamp.nanosec'),
                                                     ('twist.linear.x', 'twist.linear.y', 'twist.linear.z',
                                                      'twist.angular.x', 'twist.angular.y', 'twist.angular.z')])


def _twist_slow(msg) -> tuple:
    return (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.twist.linear.x, msg.twist.angular.z)


def twist_stamped_decoder(frame_id: str) -> Decoder:
    """decode -> (sec, nanosec, linear.x, angular.z)."""
    from geometry_msgs.msg import TwistStamped

    return Decoder(layouts.twist_stamped(frame_id), TwistStamped,
                   [('header.stamp.sec', 'header.stamp.nanosec'), ('twist.linear.x',), ('twist.angular.z',)],
                   _twist_slow)


def multi_array_layout(label: str, n: int) -> Layout:
    """Float64MultiArray with one dimension (label, n, n) and n values."""
    return layouts.float64_multi_array([(label, n, n)], 0, n)


def multi_array_encoder(label: str, n: int) -> Encoder:
    """encode(*n values)."""
    return Encoder(multi_array_layout(label, n), [('data',)])


def multi_array_decoder(label: str, n: int) -> Decoder:
    """decode -> the n values; any other Float64MultiArray -> its data (whatever its length)."""
    from std_msgs.msg import Float64MultiArray

    return Decoder(multi_array_layout(label, n), Float64MultiArray, [('data',)], lambda m: tuple(m.data))
