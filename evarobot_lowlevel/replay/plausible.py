"""Decoded bag values checked for finiteness and plausibility, and log times against header stamps.

A message with a NaN or infinite value, or one beyond the physical bound of its topic (a wheel turning at
more than 1000 rad/s, a voltage beyond 1000 V), is dropped and counted; a /wheel_voltage array that is
not [left, right] is dropped too. A bag whose log times do not follow its header stamps (an offset that
varies by more than `LOG_TIME_SLACK_S`, e.g. every log time 0) is said: /wheel_voltage, which has no
header, is matched to the joint states by log time. Either makes an estimate from the bag unreliable.
"""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel.bag.reader import BagData, TopicData

GENERIC_BOUND = 1e6  # |value| of any decoded number (m, rad, kg, ...)
BOUNDS: dict[tuple[str, str], float] = {  # tighter physical bounds: (topic, column) → max |value|
    ('/joint_states', 'velocity'): 1000.0,  # rad/s (85 m/s at the rim)
    ('/joint_states', 'effort'): 1000.0,  # N m
    ('/wheel_voltage', 'data'): 1000.0,  # V
    ('/cmd_vel', 'linear'): 100.0,  # m/s
    ('/cmd_vel', 'angular'): 100.0,  # rad/s
}
UNCHECKED = ('/diagnostics', '/clock')  # NaN there means "not reported"; /clock carries only a time
ESTIMATOR_INPUTS = ('/joint_states', '/cmd_vel', '/wheel_voltage')
LOG_TIME_SLACK_S = 1.0


def _drop(td: TopicData, bad: np.ndarray) -> None:
    keep = ~bad
    td.t_ns = td.t_ns[keep]
    td.cols = {k: v[keep] for k, v in td.cols.items()}
    if td.raw is not None:
        td.raw = [r for r, k in zip(td.raw, keep.tolist()) if k]


def check_values(bag: BagData) -> tuple[dict[str, int], list[str]]:
    """Drop the messages with non-finite or implausible values, in place: (dropped per topic, warnings)."""
    dropped: dict[str, int] = {}
    notes: list[str] = []
    for name, td in bag.topics.items():
        if name in UNCHECKED or not td.count or not td.cols:
            continue
        nonfinite = np.zeros(td.count, bool)
        beyond = np.zeros(td.count, bool)
        worst: list[str] = []
        for key, col in td.cols.items():
            if col.dtype.kind != 'f' or len(col) != td.count:
                continue
            flat = col.reshape(td.count, -1)
            nf = ~np.isfinite(flat).all(axis=1)
            bound = BOUNDS.get((name, key), GENERIC_BOUND)
            with np.errstate(invalid='ignore'):
                big = (np.abs(np.where(np.isfinite(flat), flat, 0.0)) > bound).any(axis=1)
            if big.any():
                worst.append(f'{key} beyond {bound:g}')
            nonfinite |= nf
            beyond |= big
        wrong_shape = np.zeros(td.count, bool)
        if name == '/wheel_voltage' and 'data' in td.cols and td.cols['data'].reshape(td.count, -1).shape[1] != 2:
            wrong_shape[:] = True
        bad = nonfinite | beyond | wrong_shape
        if not bad.any():
            continue
        parts = []
        if nonfinite.any():
            parts.append(f'{int(nonfinite.sum())} with NaN or inf')
        if (beyond & ~nonfinite).any():
            parts.append(f'{int((beyond & ~nonfinite).sum())} implausible ({", ".join(worst)})')
        if wrong_shape.any():
            parts.append(f'{int(wrong_shape.sum())} arrays of {td.cols["data"].reshape(td.count, -1).shape[1]} '
                         'values, not [left, right]')
        dropped[name] = int(bad.sum())
        notes.append(f'{name}: {dropped[name]} of {td.count} messages dropped: {"; ".join(parts)}')
        _drop(td, bad)
    return dropped, notes


def check_log_times(bag: BagData) -> list[str]:
    """Warnings for stamped topics whose log times do not follow their header stamps."""
    notes = []
    for name, td in bag.topics.items():
        stamps = td.cols.get('stamp_ns')
        if stamps is None or td.count < 3 or name in UNCHECKED:
            continue
        offset = (td.t_ns.astype(np.float64) - stamps.astype(np.float64)) / 1e9
        span_s = float(np.ptp(stamps)) / 1e9
        spread_s = float(np.ptp(offset))
        if spread_s > max(LOG_TIME_SLACK_S, 0.5 * span_s):
            notes.append(f'{name}: log times do not follow the header stamps (their offset varies by '
                         f'{spread_s:.3g} s over {span_s:.3g} s of stamps{"; every log time is equal" if np.ptp(td.t_ns) == 0 else ""})')
    return notes


def unreliable_reasons(dropped: dict[str, int], log_time_notes: list[str]) -> list[str]:
    """Why an estimate from a bag with these findings is unreliable (empty: nothing found)."""
    reasons = [f'{n} {t} messages dropped' for t, n in dropped.items() if t in ESTIMATOR_INPUTS]
    reasons += [note.split(':', 1)[0] + ': log times disagree with header stamps' for note in log_time_notes]
    return reasons
