"""What a streaming estimator needs from a bag, one row per joint_states sample."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from evarobot_lowlevel.bag import contract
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
    """t_ns, vel_left/right (rad/s), effort_left/right (N m), v_ref (m/s), w_ref (rad/s) per joint state.

    The reference is the latest /cmd_vel at or before each joint state (zero before the first one);
    `has_ref` says whether one had arrived.
    """
    js = bag.get('/joint_states')
    if js is None:
        raise BagError(f'{bag.path}: no /joint_states: nothing to estimate from')
    left, right = _wheel_columns(bag)
    vel, eff = js.cols['velocity'], js.cols['effort']
    if vel.shape[1] <= max(left, right) or eff.shape[1] <= max(left, right):
        raise BagError(f'{bag.path}: /joint_states lacks velocity or effort for both wheels')
    out = {'t_ns': js.t_ns, 'vel_left': vel[:, left], 'vel_right': vel[:, right],
           'effort_left': eff[:, left], 'effort_right': eff[:, right]}
    cmd = bag.get('/cmd_vel')
    n = js.count
    if cmd is None:
        out.update(v_ref=np.zeros(n), w_ref=np.zeros(n), has_ref=np.zeros(n, bool))
        return out
    idx = np.searchsorted(cmd.t_ns, js.t_ns, side='right') - 1
    has = idx >= 0
    safe = np.clip(idx, 0, None)
    out.update(v_ref=np.where(has, cmd.cols['v'][safe], 0.0), w_ref=np.where(has, cmd.cols['w'][safe], 0.0),
               has_ref=has)
    return out


def read_estimator_inputs(path: str | Path) -> dict[str, np.ndarray]:
    """`estimator_inputs` of the bag at `path`, reading only /joint_states and /cmd_vel."""
    return estimator_inputs(read_bag(path, ['/joint_states', '/cmd_vel']))
