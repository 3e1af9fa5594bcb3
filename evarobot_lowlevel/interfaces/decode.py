"""Decode the contract's message types from raw CDR into numpy columns, vectorised where the layout is fixed.

Messages are grouped by length; the first of a group gives the layout (frame ids, names, lengths) through
the typestore, and every message of the group whose constant bytes match is read in one numpy view. The
rest (other strings, big-endian CDR) go through the typestore, re-serialized little-endian, and are
grouped again, so any valid bag decodes, only slower.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from evarobot_lowlevel.interfaces import contract, layouts
from evarobot_lowlevel.interfaces.cdr import Layout, stack, stamp_ns
from evarobot_lowlevel.errors import BagError

Columns = dict[str, np.ndarray]
Meta = dict[str, object]


def _yaw(rec: np.ndarray, q: str) -> np.ndarray:
    x, y, z, w = (rec[f'{q}.{a}'] for a in 'xyzw')
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _twist_cols(rec: np.ndarray) -> Columns:
    return {'stamp_ns': stamp_ns(rec), 'v': rec['twist.linear.x'], 'w': rec['twist.angular.z'],
            'linear': np.column_stack([rec[f'twist.linear.{a}'] for a in 'xyz']),
            'angular': np.column_stack([rec[f'twist.angular.{a}'] for a in 'xyz'])}


def _odom_cols(rec: np.ndarray) -> Columns:
    return {'stamp_ns': stamp_ns(rec), 'x': rec['pose.pose.position.x'], 'y': rec['pose.pose.position.y'],
            'yaw': _yaw(rec, 'pose.pose.orientation'), 'v': rec['twist.twist.linear.x'],
            'w': rec['twist.twist.angular.z']}


def _inertia_cols(rec: np.ndarray) -> Columns:
    cols = {'stamp_ns': stamp_ns(rec), 'm': rec['inertia.m']}
    cols.update({f'com_{a}': rec[f'inertia.com.{a}'] for a in 'xyz'})
    cols.update({n: rec[f'inertia.{n}'] for n in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')})
    return cols


def _frame(msg: object) -> str:
    return msg.header.frame_id  # type: ignore[attr-defined]


# msgtype → (layout of a decoded message, columns of records, constants of a decoded message)
FIXED: dict[str, tuple[Callable[[object], Layout], Callable[[np.ndarray], Columns], Callable[[object], Meta]]] = {
    'rosgraph_msgs/msg/Clock': (lambda m: layouts.clock(), lambda r: {'clock_ns': stamp_ns(r, 'clock')},
                                lambda m: {}),
    'geometry_msgs/msg/TwistStamped': (lambda m: layouts.twist_stamped(_frame(m)), _twist_cols,
                                       lambda m: {'frame_id': _frame(m)}),
    'geometry_msgs/msg/Twist': (lambda m: layouts.twist(), lambda r: {'v': r['linear.x'], 'w': r['angular.z']},
                                lambda m: {}),
    'sensor_msgs/msg/JointState': (
        lambda m: layouts.joint_state(_frame(m), m.name, len(m.position), len(m.velocity), len(m.effort)),
        lambda r: {'stamp_ns': stamp_ns(r), 'position': r['position'], 'velocity': r['velocity'],
                   'effort': r['effort']},
        lambda m: {'frame_id': _frame(m), 'names': list(m.name)}),
    'nav_msgs/msg/Odometry': (lambda m: layouts.odometry(_frame(m), m.child_frame_id), _odom_cols,
                              lambda m: {'frame_id': _frame(m), 'child_frame_id': m.child_frame_id}),
    'std_msgs/msg/Float64MultiArray': (
        lambda m: layouts.float64_multi_array([(d.label, d.size, d.stride) for d in m.layout.dim],
                                              m.layout.data_offset, len(m.data)),
        lambda r: {'data': r['data']},
        lambda m: {'labels': [d.label for d in m.layout.dim]}),
    'geometry_msgs/msg/PoseStamped': (
        lambda m: layouts.pose_stamped(_frame(m)),
        lambda r: {'stamp_ns': stamp_ns(r), 'x': r['pose.position.x'], 'y': r['pose.position.y'],
                   'yaw': _yaw(r, 'pose.orientation')},
        lambda m: {'frame_id': _frame(m)}),
    'geometry_msgs/msg/InertiaStamped': (lambda m: layouts.inertia_stamped(_frame(m)), _inertia_cols,
                                         lambda m: {'frame_id': _frame(m)}),
    'std_msgs/msg/Float64': (lambda m: layouts.float64(), lambda r: {'data': r['data']}, lambda m: {}),
}


def _concat(parts: list[tuple[np.ndarray, Columns]], n: int) -> Columns:
    """Columns of all messages in bag order from (indices, columns) groups."""
    names = set(parts[0][1])
    for _, cols in parts[1:]:
        if set(cols) != names or any(cols[k].shape[1:] != parts[0][1][k].shape[1:] for k in names):
            raise BagError('messages differ in sequence lengths; cannot tabulate')
    out = {}
    for name in names:
        first = parts[0][1][name]
        col = np.empty((n, *first.shape[1:]), first.dtype)
        for idx, cols in parts:
            col[idx] = cols[name]
        out[name] = col
    return out


def decode_fixed(msgtype: str, msgs: Sequence[bytes | memoryview], typestore: object) -> tuple[Columns, Meta]:
    """Columns of a fixed-layout type; see the module docstring."""
    layout_of, columns, meta_of = FIXED[msgtype]
    n = len(msgs)
    lengths = np.fromiter((len(m) for m in msgs), np.int64, n)
    pending = np.arange(n)
    rewritten: dict[int, bytes] = {}
    parts: list[tuple[np.ndarray, Columns]] = []
    meta: Meta = {}
    name_sets: list[list[str]] = []  # JointState: the distinct name lists, and per row which one
    for _round in range(2):
        left = []
        for length in np.unique(lengths[pending]):
            idx = pending[lengths[pending] == length]
            while len(idx):
                group = [rewritten.get(i, msgs[i]) for i in idx]
                raw = stack(group)
                first = typestore.deserialize_cdr(bytes(group[0]), msgtype)  # type: ignore[attr-defined]
                meta = meta or meta_of(first)
                ok = layout_of(first).matches(raw)
                if ok.any():
                    cols = columns(layout_of(first).decode(raw[ok]))
                    if msgtype == 'sensor_msgs/msg/JointState':
                        names = list(first.name)  # type: ignore[attr-defined]
                        if names not in name_sets:
                            name_sets.append(names)
                        cols['name_set'] = np.full(int(ok.sum()), name_sets.index(names), np.int64)
                    parts.append((idx[ok], cols))
                if ok[0]:
                    idx = idx[~ok]
                    continue
                left.extend(idx.tolist())  # first did not match its own layout: big endian or padded
                break
        if not left:
            break
        for i in left:
            msg = typestore.deserialize_cdr(bytes(rewritten.get(i, msgs[i])), msgtype)  # type: ignore[attr-defined]
            rewritten[i] = bytes(typestore.serialize_cdr(msg, msgtype, little_endian=True))  # type: ignore[attr-defined]
            lengths[i] = len(rewritten[i])
        pending = np.asarray(left)
    else:
        raise BagError(f'{msgtype}: messages do not follow their own layout')
    if name_sets:
        meta['name_sets'] = name_sets
    return _concat(parts, n), meta


def decode_diagnostics(msgs: Sequence[bytes | memoryview], typestore: object) -> tuple[Columns, Meta]:
    """The estimator's DiagnosticStatus per message: level, message and every KeyValue (float or NaN).

    The estimator's status is the first one named after an estimator node (/estimator, /robot1/estimator,
    or a legacy evarobot_lowlevel/estimator); only statuses of that name are read (a namespaced robot's
    bag holds the /diagnostics of every robot on its domain)."""
    rows: list[dict[str, str]] = []
    name: str | None = None
    stamps, levels, texts = [], [], []
    for raw in msgs:
        msg = typestore.deserialize_cdr(bytes(raw), 'diagnostic_msgs/msg/DiagnosticArray')  # type: ignore[attr-defined]
        if name is None:
            name = next((s.name for s in msg.status if contract.is_status_of(s.name, contract.ESTIMATOR_NODE)), None)
        status = next((s for s in msg.status if s.name == name), None) if name is not None else None
        if status is None:
            continue
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        levels.append(int(status.level))
        texts.append(status.message)
        rows.append({kv.key: kv.value for kv in status.values})
    keys = sorted({k for row in rows for k in row})
    cols: Columns = {'stamp_ns': np.asarray(stamps, np.int64), 'level': np.asarray(levels, np.int64)}
    meta: Meta = {'message': texts, 'mode': [row.get('mode', '') for row in rows]}
    for key in keys:
        if key == 'mode':
            continue
        cols[key] = np.array([_float(row.get(key)) for row in rows], np.float64)
    meta['present'] = len(rows) == len(msgs)
    return cols, meta


def _float(text: str | None) -> float:
    try:
        return float(text) if text is not None else float('nan')
    except ValueError:
        return float('nan')


def decode_topic(msgtype: str, msgs: Sequence[bytes | memoryview], typestore: object) -> tuple[Columns, Meta]:
    """Columns and constants of one topic's messages (empty columns for types we do not tabulate)."""
    if not msgs:
        return {}, {}
    if msgtype in FIXED:
        return decode_fixed(msgtype, msgs, typestore)
    if msgtype == 'diagnostic_msgs/msg/DiagnosticArray':
        return decode_diagnostics(msgs, typestore)
    return {}, {}
