"""What calibration reads from a bag: the wheel signals at the joint_states samples and a pose reference."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.replay.inputs import estimator_inputs
from evarobot_lowlevel.bag.reader import BagData, read_bag, require_bag
from evarobot_lowlevel.errors import BagError

Array = NDArray[np.float64]
POSE_TYPES = ('nav_msgs/msg/Odometry', 'geometry_msgs/msg/PoseStamped')
MIN_SAMPLES = 200  # fewer joint_states than this cannot be calibrated from
MIN_VOLTAGE_SHARE = 0.99  # share of the samples with a /wheel_voltage before them: else no voltage (NaN: left out)


@dataclasses.dataclass(frozen=True)
class PoseTrack:
    """An external pose reference of the axle centre (motion capture, simulation ground truth)."""

    topic: str
    time_s: Array
    x_m: Array
    y_m: Array
    yaw_rad: Array  # unwrapped


@dataclasses.dataclass(frozen=True)
class WheelRecord:
    """One bag's wheel signals, one row per joint_states sample, columns [left, right] as joint_states."""

    path: str
    time_s: Array  # header stamps, from the first sample on
    position_rad: Array
    velocity_rad_s: Array
    current_a: Array | None  # effort / the recording model's eta K_t (None: joint_states without effort)
    voltage_v: Array | None  # mean /wheel_voltage applied over [t_j-1, t_j) (row 0 NaN; None: no voltage)
    reference: PoseTrack | None
    command_v_w: Array | None = None  # the latest /cmd_vel (v m/s, w rad/s) at each sample (None: no commands)
    voltages_per_sample: float = 1.0  # median /wheel_voltage messages between two samples (1: the control rate)
    notes: tuple[str, ...] = ()

    @property
    def period_s(self) -> float:
        """Median time between two joint_states samples."""
        return float(np.median(np.diff(self.time_s)))

    @property
    def duration_s(self) -> float:
        """Time from the first to the last sample."""
        return float(self.time_s[-1] - self.time_s[0])


def _wheel_indices(bag: BagData) -> tuple[int, int]:
    """Columns of the left and right wheel in /joint_states (unnamed pairs: [left, right])."""
    names = list(bag.topics['/joint_states'].meta.get('names', []))
    if all(n in names for n in contract.JOINT_NAMES):
        return names.index(contract.JOINT_NAMES[0]), names.index(contract.JOINT_NAMES[1])
    return 0, 1


def _pose_track(bag: BagData, topic: str, start_ns: int) -> PoseTrack:
    """The reference topic's poses (header stamps), in time order, yaw unwrapped."""
    msgtype = bag.types.get(topic)
    if msgtype is None:
        raise BagError(f'{bag.path}: no topic {topic} (the --reference-topic); topics: {", ".join(sorted(bag.types))}')
    if msgtype not in POSE_TYPES:
        raise BagError(f'{bag.path}: --reference-topic {topic} has type {msgtype}, expected one of {", ".join(POSE_TYPES)}')
    data = bag.get(topic)
    if data is None or data.count < 3:
        raise BagError(f'{bag.path}: --reference-topic {topic} has fewer than 3 messages')
    stamps = np.asarray(data.cols.get('stamp_ns', data.t_ns), np.int64)
    order = np.argsort(stamps, kind='stable')
    t = (stamps[order] - start_ns) / 1e9
    keep = np.concatenate([[True], np.diff(t) > 0])  # repeated stamps: the first
    cols = [np.asarray(data.cols[k], np.float64)[order][keep] for k in ('x', 'y', 'yaw')]
    if not all(np.all(np.isfinite(c)) for c in cols):
        raise BagError(f'{bag.path}: --reference-topic {topic} has non-finite poses')
    return PoseTrack(topic, t[keep], cols[0], cols[1], np.unwrap(cols[2]))


def voltage_one_later(rec: WheelRecord) -> WheelRecord:
    """The record with each sample's voltage taken from the next sample: for bags whose /wheel_voltage is
    timed at the end of the period it was applied over (a live recording) instead of at its start."""
    assert rec.voltage_v is not None
    later = np.vstack([rec.voltage_v[1:], np.full((1, 2), np.nan)])
    return dataclasses.replace(rec, voltage_v=later)


def read_wheel_record(path: str | Path, torque_per_a: float, reference_topic: str | None) -> WheelRecord:
    """Read one bag. `torque_per_a` is the recording model's eta K_t: effort / it is the measured current.

    Raises BagError (one line) for a bag without usable /joint_states or without the asked reference.
    """
    require_bag(Path(path))
    topics = ['/joint_states', '/wheel_voltage', '/cmd_vel', '/cmd_vel_unstamped'] + ([reference_topic] if reference_topic else [])
    bag = read_bag(path, topics)
    inp = estimator_inputs(bag)  # BagError without /joint_states
    js = bag.topics['/joint_states']
    n = js.count
    if n < MIN_SAMPLES:
        raise BagError(f'{path}: /joint_states has {n} samples; calibration needs at least {MIN_SAMPLES}')
    left, right = _wheel_indices(bag)
    pos = np.asarray(js.cols['position'], np.float64)
    if pos.ndim != 2 or pos.shape[1] <= max(left, right):
        raise BagError(f'{path}: /joint_states lacks positions for both wheels')
    stamps = np.asarray(inp['stamp_ns'], np.int64)
    if np.any(np.diff(stamps) <= 0):
        raise BagError(f'{path}: /joint_states stamps do not increase; cannot calibrate')
    position = pos[:, [left, right]]
    velocity = np.column_stack([inp['vel_left'], inp['vel_right']])
    notes: list[str] = []
    effort = np.column_stack([inp['effort_left'], inp['effort_right']])
    current = None
    if np.isfinite(effort).all():
        current = effort / torque_per_a
    else:
        notes.append('/joint_states carry no effort (no measured current)')
    voltage = None
    count = np.asarray(inp['volt_count'], np.float64)
    if np.mean(count[1:] > 0) >= MIN_VOLTAGE_SHARE:  # a live bag's first sample or two come before any voltage
        voltage = np.column_stack([inp['volt_left'], inp['volt_right']]) / np.where(count > 0, count, np.nan)[:, None]
    else:
        notes.append('/wheel_voltage missing between many joint_states samples (no voltage)')
    good = np.isfinite(position).all() and np.isfinite(velocity).all()
    if not good:
        raise BagError(f'{path}: /joint_states has non-finite positions or velocities')
    ref = _pose_track(bag, reference_topic, int(stamps[0])) if reference_topic else None
    command = None
    if np.asarray(inp['has_ref']).any():
        command = np.column_stack([inp['v_ref'], inp['w_ref']])
    else:
        notes.append('no /cmd_vel: the torque fit is ordinary least squares, biased by the closed loop')
    per_sample = float(np.median(count[1:][count[1:] > 0])) if (count[1:] > 0).any() else 0.0
    return WheelRecord(str(path), (stamps - stamps[0]) / 1e9, position, velocity, current, voltage, ref, command,
                       per_sample, tuple(notes))
