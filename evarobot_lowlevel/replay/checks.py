"""Content checks before a bag is estimated from or analysed: what was recorded is made consistent, and said.

- joint names and order: every /joint_states row is reordered to [left_wheel_joint, right_wheel_joint] by
  name; rows without both wheel names are refused (`require_wheels`) or dropped;
- duplicated messages (the same header stamp again, on topics with a header) are dropped, keeping the first;
- stamps going backwards and holes longer than `HOLE_PERIODS` sample periods split /joint_states into
  segments, so the estimator can be restarted on each (a hole or a jump back is not one sample period).

Every change is a warning line; `check_bag` returns them and the segments (row ranges of /joint_states).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.reader import BagData, TopicData
from evarobot_lowlevel.errors import BagError

HOLE_PERIODS = 10


@dataclasses.dataclass
class Checked:
    """Warnings, and the /joint_states segments (start, stop) rows, after `check_bag`."""

    warnings: list[str]
    segments: list[tuple[int, int]]
    dropped: dict[str, int] = dataclasses.field(default_factory=dict)  # topic → messages dropped (bad values)
    unreliable: list[str] = dataclasses.field(default_factory=list)  # why an estimate from the bag is unreliable


def _take(td: TopicData, keep: np.ndarray) -> None:
    """Keep rows `keep` (bool mask or indices) of a decoded topic, in place."""
    td.t_ns = td.t_ns[keep]
    td.cols = {k: v[keep] for k, v in td.cols.items()}
    if td.raw is not None:
        idx = np.flatnonzero(keep) if keep.dtype == bool else keep
        td.raw = [td.raw[i] for i in idx.tolist()]


def _stamps(td: TopicData) -> np.ndarray:
    return td.cols['stamp_ns'] if 'stamp_ns' in td.cols else td.t_ns


def dedupe(td: TopicData) -> str | None:
    """Drop rows whose stamp repeats an earlier row's (the first is kept); the warning, if any."""
    stamps = _stamps(td)
    if len(stamps) < 2:
        return None
    _, first = np.unique(stamps, return_index=True)
    if len(first) == len(stamps):
        return None
    keep = np.zeros(len(stamps), bool)
    keep[first] = True
    dropped = np.flatnonzero(~keep)
    source = first[np.searchsorted(np.unique(stamps), stamps[dropped])]
    numeric = [v for k, v in td.cols.items() if k != 'name_set' and v.dtype.kind == 'f']
    same = np.ones(len(dropped), bool)
    for col in numeric:
        a, b = col[dropped], col[source]
        eq = (a == b) | (np.isnan(a) & np.isnan(b))
        same &= eq.reshape(len(dropped), -1).all(axis=1)
    _take(td, keep)
    differ = int((~same).sum())
    extra = f' ({differ} of them with other values: the first kept)' if differ else ''
    return f'{td.name}: {len(dropped)} duplicated messages (same stamp) dropped{extra}'


def reorder_wheels(td: TopicData, *, require_wheels: bool) -> list[str]:
    """Columns of /joint_states as [left, right] wheel by name, row by row; warnings."""
    sets = td.meta.get('name_sets') or [list(td.meta.get('names', []))]
    row_set = td.cols.get('name_set', np.zeros(td.count, np.int64))
    wheels = list(contract.JOINT_NAMES)
    notes = []
    bad = [i for i, names in enumerate(sets) if not all(w in names for w in wheels)]
    if bad:
        rows = int(np.isin(row_set, bad).sum())
        shown = ', '.join(str(sets[i]) for i in bad[:3])
        if require_wheels or rows == td.count:
            raise BagError(f'{td.name}: {rows} messages without the wheel joint names {wheels} (names {shown})')
        _take(td, ~np.isin(row_set, bad))
        row_set = td.cols.get('name_set', np.zeros(td.count, np.int64))
        notes.append(f'{td.name}: {rows} messages without the wheel joint names {wheels} dropped')
    reordered = 0
    for key in ('position', 'velocity', 'effort'):
        col = td.cols.get(key)
        if col is None or not col.size:
            continue
        out = np.empty((len(col), 2), col.dtype)
        for i, names in enumerate(sets):
            rows = row_set == i
            if not rows.any():
                continue
            idx = [names.index(w) for w in wheels]
            if col.shape[1] <= max(idx):
                raise BagError(f'{td.name}: {key} has {col.shape[1]} values for names {names}')
            out[rows] = col[rows][:, idx]
            if key == 'velocity' and idx != [0, 1]:
                reordered += int(rows.sum())
        td.cols[key] = out
    if reordered:
        notes.append(f'{td.name}: {reordered} messages list the wheels in another order or among other joints: '
                     'reordered by name')
    td.meta['names'] = wheels
    td.meta['name_sets'] = [wheels]
    td.cols['name_set'] = np.zeros(td.count, np.int64)
    return notes


def segments(td: TopicData) -> tuple[list[tuple[int, int]], list[str]]:
    """Row ranges of `td` between stamps going backwards and holes over HOLE_PERIODS periods; warnings."""
    stamps = _stamps(td)
    n = len(stamps)
    if n < 3:
        return [(0, n)] if n else [], []
    diff = np.diff(stamps)
    positive = diff[diff > 0]
    period = float(np.median(positive)) if len(positive) else 0.0
    back = np.flatnonzero(diff <= 0) + 1
    holes = np.flatnonzero(diff > HOLE_PERIODS * period) + 1 if period > 0 else np.zeros(0, np.intp)
    cuts = np.union1d(back, holes).astype(int).tolist()
    notes = []
    if len(back):
        notes.append(f'{td.name}: stamps go backwards at {len(back)} places (first at {stamps[back[0]] / 1e9:.6g} s): '
                     'split into segments')
    if len(holes):
        worst = float(diff[holes - 1].max()) / 1e9
        notes.append(f'{td.name}: {len(holes)} holes longer than {HOLE_PERIODS} sample periods ({period / 1e9:.6g} s; '
                     f'longest {worst:.6g} s, first at {stamps[holes[0] - 1] / 1e9:.6g} s): split into segments')
    bounds = [0, *cuts, n]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a], notes


def check_bag(bag: BagData, *, require_wheels: bool = False) -> Checked:
    """Make the bag's decoded topics consistent, in place; the warnings and the /joint_states segments."""
    from evarobot_lowlevel.replay.plausible import check_log_times, check_values, unreliable_reasons

    notes = list(bag.losses)
    times = check_log_times(bag)
    dropped, bad_values = check_values(bag)
    notes += bad_values + times
    reasons = unreliable_reasons(dropped, times)
    for td in bag.topics.values():
        if td.count and 'stamp_ns' in td.cols:  # headerless topics carry no stamp of their own to compare
            note = dedupe(td)
            if note:
                notes.append(note)
    js = bag.get('/joint_states')
    if js is None or not js.cols:
        if require_wheels:
            raise BagError(f'{bag.path}: no /joint_states: nothing to estimate from')
        return Checked(notes, [], dropped, reasons)
    try:
        notes += reorder_wheels(js, require_wheels=require_wheels)
    except BagError as err:
        raise BagError(f'{bag.path}: {err}') from None
    cmd = bag.get('/cmd_vel')
    if cmd is not None and cmd.cols and np.any(np.diff(_stamps(cmd)) < 0):
        order = np.argsort(_stamps(cmd), kind='stable')
        _take(cmd, order)
        notes.append('/cmd_vel: stamps go backwards: sorted by stamp')
    segs, more = segments(js)
    return Checked(notes + more, segs, dropped, reasons)


def segment_bag(bag: BagData, start: int, stop: int) -> BagData:
    """A shallow copy of `bag` whose /joint_states holds rows [start, stop) only."""
    js = bag.topics['/joint_states']
    part = dataclasses.replace(js, t_ns=js.t_ns[start:stop], cols={k: v[start:stop] for k, v in js.cols.items()},
                               raw=js.raw[start:stop] if js.raw is not None else None)
    return dataclasses.replace(bag, topics={**bag.topics, '/joint_states': part})


def estimate_segments(bag: BagData, scenario: object, checked: Checked, run_estimator, *, progress=None):
    """`run_estimator` on each /joint_states segment with a fresh estimator; the runs joined in one result."""
    from evarobot_lowlevel.replay.estimate import Reestimate

    segs = checked.segments or [(0, bag.topics['/joint_states'].count)]
    results = [run_estimator(segment_bag(bag, a, b) if len(segs) > 1 else bag, scenario,
                             progress=progress if len(segs) == 1 else None) for a, b in segs]
    if len(results) == 1:
        return results[0]
    notes = list(dict.fromkeys(n for r in results for n in r.notes))
    notes.append(f'the estimator was restarted at each of the {len(results)} segments')
    return Reestimate(results[0].scenario, np.concatenate([r.t_ns for r in results]),
                      [e for r in results for e in r.estimates], sum(r.samples for r in results),
                      sum(r.missing_reference for r in results), notes)
