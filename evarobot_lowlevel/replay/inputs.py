"""What a streaming estimator needs from a bag, one row per joint_states sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.bag.reader import BagData, read_bag
from evarobot_lowlevel.errors import BagError


def _wheel_columns(bag: BagData) -> tuple[int, int]:
    """Column indices of the left and right wheel in /joint_states."""
    names = list(bag.topics['/joint_states'].meta.get('names', []))
    if all(n in names for n in contract.JOINT_NAMES):
        return names.index(contract.JOINT_NAMES[0]), names.index(contract.JOINT_NAMES[1])
    if len(names) == 2:
        return 0, 1  # unnamed wheels: [left, right] as the contract orders them
    raise BagError(f'{bag.path}: /joint_states names {names} do not include {list(contract.JOINT_NAMES)}')


def estimator_inputs(bag: BagData) -> dict[str, np.ndarray]:
    """t_ns, stamp_ns, vel_left/right (rad/s), effort_left/right (N m, NaN: joint_states without effort),
    v_ref (m/s), w_ref (rad/s), volt_left/right (sums of /wheel_voltage since the previous joint state)
    and volt_count per joint state.

    The reference is the latest command at or before each joint state (zero before the first one);
    `has_ref` says whether one had arrived. Commands are /cmd_vel and a teleop's /cmd_vel_unstamped
    (`command_times`). The voltages of joint state j are those with bag times in
    [t_j-1, t_j) (each is applied over the control period that starts at its time).
    """
    js = bag.get('/joint_states')
    if js is None:
        raise BagError(f'{bag.path}: no /joint_states: nothing to estimate from')
    left, right = _wheel_columns(bag)
    vel, eff = js.cols['velocity'], js.cols['effort']
    n = js.count
    if vel.shape[1] <= max(left, right):
        raise BagError(f'{bag.path}: /joint_states lacks velocity for both wheels')
    if eff.shape[1] <= max(left, right):  # no effort (as many drivers publish)
        eff_l = eff_r = np.full(n, np.nan)
    else:
        eff_l, eff_r = eff[:, left], eff[:, right]
    out = {'t_ns': js.t_ns, 'stamp_ns': js.cols.get('stamp_ns', js.t_ns), 'vel_left': vel[:, left],
           'vel_right': vel[:, right], 'effort_left': eff_l, 'effort_right': eff_r}
    out.update(_voltages(bag, js.t_ns))
    cmd_ns, cmd_v, cmd_w = command_times(bag)
    if not len(cmd_ns):
        out.update(v_ref=np.zeros(n), w_ref=np.zeros(n), has_ref=np.zeros(n, bool))
        return out
    idx = np.searchsorted(cmd_ns, js.t_ns, side='right') - 1
    has = idx >= 0
    safe = np.clip(idx, 0, None)
    out.update(v_ref=np.where(has, cmd_v[safe], 0.0), w_ref=np.where(has, cmd_w[safe], 0.0), has_ref=has)
    return out


COMMAND_TOPICS = ('/cmd_vel', '/cmd_vel_unstamped')
ARRIVAL_AFTER_NS = 1  # an arrival-timed command applies to the samples stamped after its arrival


def command_times(bag: BagData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every command of /cmd_vel and /cmd_vel_unstamped as (time ns, v, w), in time order.

    A command's time is the one the live nodes give it: a /cmd_vel stamp on the graph's clock (within
    STAMP_TOLERANCE_S of its bag time), else its arrival, which is its bag time (the recorder times a
    headerless message, or one stamped on another clock, by the newest stamp it has seen) plus 1 ns. The
    live estimator times such a command by the joint_states sample it has just used, so the command is
    the reference from the next sample on, not for that sample itself (ARRIVAL_AFTER_NS).
    """
    times, vs, ws = [], [], []
    for name in COMMAND_TOPICS:
        cmd = bag.get(name)
        if cmd is None or 'v' not in cmd.cols:
            continue
        t_ns = np.asarray(cmd.t_ns, np.int64)
        if 'stamp_ns' in cmd.cols:  # TwistStamped
            stamp = np.asarray(cmd.cols['stamp_ns'], np.int64)
            # a zero stamp is plant time 0 only at bag time 0 (a trajectory's first command); later, an unset stamp
            on_clock = ((stamp > 0) | (t_ns == 0)) & (np.abs(stamp - t_ns) <= int(contract.STAMP_TOLERANCE_S * 1e9))
        else:  # Twist (cmd_vel_unstamped): no stamp, timed by its arrival
            stamp, on_clock = t_ns, np.zeros(len(t_ns), bool)
        times.append(np.where(on_clock, stamp, t_ns + ARRIVAL_AFTER_NS))
        vs.append(np.asarray(cmd.cols['v'], np.float64))
        ws.append(np.asarray(cmd.cols['w'], np.float64))
    if not times:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0)
    t_all = np.concatenate(times)
    order = np.argsort(t_all, kind='stable')
    return t_all[order], np.concatenate(vs)[order], np.concatenate(ws)[order]


def _voltages(bag: BagData, t_ns: np.ndarray) -> dict[str, np.ndarray]:
    """Per joint state: sums and count of the /wheel_voltage samples in [t_j-1, t_j) (zeros without them)."""
    n = len(t_ns)
    volt = bag.get('/wheel_voltage')
    data = volt.cols.get('data') if volt is not None else None
    if data is None or not len(data) or np.asarray(data).ndim != 2 or np.asarray(data).shape[1] < 2:
        return {'volt_left': np.zeros(n), 'volt_right': np.zeros(n), 'volt_count': np.zeros(n, np.int64)}
    data = np.asarray(data, np.float64)
    good = np.all(np.isfinite(data[:, :2]), axis=1)
    csum = np.vstack([np.zeros((1, 3)), np.cumsum(np.column_stack([np.where(good[:, None], data[:, :2], 0.0),
                                                                   good]), axis=0)])
    upto = np.searchsorted(volt.t_ns, t_ns, side='left')  # voltages before t_j
    start = np.concatenate([[0], upto[:-1]])
    sums = csum[upto] - csum[start]
    return {'volt_left': sums[:, 0], 'volt_right': sums[:, 1], 'volt_count': np.rint(sums[:, 2]).astype(np.int64)}


def read_estimator_inputs(path: str | Path) -> dict[str, np.ndarray]:
    """`estimator_inputs` of the bag at `path`, reading only /joint_states, the commands and /wheel_voltage."""
    return estimator_inputs(read_bag(path, ['/joint_states', *COMMAND_TOPICS, '/wheel_voltage']))
