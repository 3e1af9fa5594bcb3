"""The streaming estimator's per-sample step as a compiled kernel, and a loop of it over recorded samples.

`Estimator.update` (estimation/estimator.py) is, per joint_states sample:

    stamp -> recovered time t (estimation.stamps), dt = t - t_prev; reject dt <= 0
    no velocities: speed = position difference / dt (the first such sample only anchors the positions)
    no effort: torque = EstimatorModel.torque_from_voltage(mean /wheel_voltage since the last sample,
               mean wheel speed); reject a sample with no voltage since the last one
    v = r (w_r + w_l) / 2, w = r (w_r - w_l) / L  (inverse of eq. 7); the estimator's update
    (paper.paper_update or robust.estimator.robust_update) on v, w, tau_r + tau_l, tau_r - tau_l and the reference
    on success: smoothed input rate and stamp jitter, the sample becomes the previous one

Here the same steps run on flat arrays (`SS_*` streaming state, `NS_*` stamps in ns, `SK_*` constants),
so one call per sample replaces a dozen Python operations, and `run_samples` feeds a whole bag and
snapshots the state at the publish times without going back to Python. The kernels are compiled
without fastmath (as Python evaluates them) and call the estimators' updates as functions of their own,
compiled with the project's flags as when Python calls them: results are bit for bit those of the
Python steps.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel import _jit
from evarobot_lowlevel.estimation.paper import PS_SIZE, paper_update
from evarobot_lowlevel.estimation.robust.estimator import robust_update
from evarobot_lowlevel.estimation.robust.layout import BS_SIZE, ES_SNAP
from evarobot_lowlevel.estimation.stamps import clock_step
from evarobot_lowlevel.state_layouts import Layout

if _jit.ENABLED:
    import numba

    def _exact(func):  # type: ignore[no-untyped-def]
        """Compiled without fastmath: the arithmetic of the Python it replaces, operation for operation."""
        return numba.njit(cache=True, nogil=True, inline='always')(func)

    def _entry(func):  # type: ignore[no-untyped-def]
        """Like `_exact`, as a function of its own (called from Python)."""
        return numba.njit(cache=True, nogil=True)(func)
else:
    _exact = _entry = lambda func: func  # noqa: E731


def _own(func):  # type: ignore[no-untyped-def]
    """A kernel compiled as a function of its own with its flags (not inlined into the exact kernels)."""
    return _jit.cold_kernel(getattr(func, 'py_func', func))


_paper_update = _own(paper_update)
_robust_update = _own(robust_update)
_clock_step = _own(clock_step)

# Streaming state (floats); [left, right] pairs.
STREAM = Layout('SS_', (
    ('SS_HAVE', 1, 'a stamp taken yet (a sample used, or positions anchored)'),
    ('SS_T', 1, 'recovered time of the last sample (s from the first)'),
    ('SS_PERIOD', 1, 'recovered period (s)'),
    ('SS_PREV_VEL', 2, 'its wheel speeds (rad/s)'),
    ('SS_PREV_POS', 2, 'its wheel positions (rad)'),
    ('SS_VOLT', 2, 'the voltage sums since it (V)'),
    ('SS_VOLT_N', 1, 'their count (periods)'),
    ('SS_DT_MEAN', 1, 'smoothed interval (s)'),
    ('SS_JITTER_VAR', 1, 'stamp jitter variance (s^2)'),
    ('SS_SAMPLES', 1, 'samples used'),
    ('SS_REJECTED', 1, 'samples rejected'),
    ('SS_VOLTAGE', 1, 'torque from voltage (1) or effort (0)'),
))
# Stamps (int64 ns).
STAMPS = Layout('NS_', (
    ('NS_LAST', 1, 'of the last sample used'),
    ('NS_FIRST', 1, 'of the first'),
    ('NS_PERIOD', 1, 'the nominal period'),
))
# Constants.
CONSTANTS = Layout('SK_', (
    ('SK_ROBUST', 1, 'mode: 1 robust, 0 paper'),
    ('SK_GAMMA', 1, 'forgetting factor'),
    ('SK_PERIOD', 1, 'nominal period (s)'),
    ('SK_INV_PERIOD', 1, 'its inverse (1/s)'),
    ('SK_ALPHA', 1, 'clock tracker gain alpha'),
    ('SK_BETA', 1, 'clock tracker gain beta'),
    ('SK_R', 1, 'wheel radius (m)'),
    ('SK_SEP', 1, 'wheel separation (m)'),
    ('SK_TORQUE_PER_A', 1, 'motor model: torque per ampere (N m/A)'),
    ('SK_EMF', 1, 'motor model: EMF per wheel speed (V s/rad)'),
    ('SK_RESISTANCE', 1, 'motor model: resistance (ohm)'),
    ('SK_K_L', 1, 'left wheel radius multiplier (its radius is r k_l)'),
    ('SK_K_R', 1, 'right wheel radius multiplier'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
SS_HAVE = 0  # 1 slot: a stamp taken yet (a sample used, or positions anchored)
SS_T = 1  # 1 slot: recovered time of the last sample (s from the first)
SS_PERIOD = 2  # 1 slot: recovered period (s)
SS_PREV_VEL = 3  # 2 slots: its wheel speeds (rad/s)
SS_PREV_POS = 5  # 2 slots: its wheel positions (rad)
SS_VOLT = 7  # 2 slots: the voltage sums since it (V)
SS_VOLT_N = 9  # 1 slot: their count (periods)
SS_DT_MEAN = 10  # 1 slot: smoothed interval (s)
SS_JITTER_VAR = 11  # 1 slot: stamp jitter variance (s^2)
SS_SAMPLES = 12  # 1 slot: samples used
SS_REJECTED = 13  # 1 slot: samples rejected
SS_VOLTAGE = 14  # 1 slot: torque from voltage (1) or effort (0)
SS_SIZE = 15
NS_LAST = 0  # 1 slot: of the last sample used
NS_FIRST = 1  # 1 slot: of the first
NS_PERIOD = 2  # 1 slot: the nominal period
NS_SIZE = 3
SK_ROBUST = 0  # 1 slot: mode: 1 robust, 0 paper
SK_GAMMA = 1  # 1 slot: forgetting factor
SK_PERIOD = 2  # 1 slot: nominal period (s)
SK_INV_PERIOD = 3  # 1 slot: its inverse (1/s)
SK_ALPHA = 4  # 1 slot: clock tracker gain alpha
SK_BETA = 5  # 1 slot: clock tracker gain beta
SK_R = 6  # 1 slot: wheel radius (m)
SK_SEP = 7  # 1 slot: wheel separation (m)
SK_TORQUE_PER_A = 8  # 1 slot: motor model: torque per ampere (N m/A)
SK_EMF = 9  # 1 slot: motor model: EMF per wheel speed (V s/rad)
SK_RESISTANCE = 10  # 1 slot: motor model: resistance (ohm)
SK_K_L = 11  # 1 slot: left wheel radius multiplier (its radius is r k_l)
SK_K_R = 12  # 1 slot: right wheel radius multiplier
SK_SIZE = 13
# --- end of generated ---


@_exact
def add_voltage(ss: np.ndarray, left_v: float, right_v: float, periods: float) -> None:
    """Sum the applied voltages of `periods` control periods (ignored unless finite and periods > 0)."""
    if math.isfinite(left_v) and math.isfinite(right_v) and periods > 0:
        ss[SS_VOLT] += left_v
        ss[SS_VOLT + 1] += right_v
        ss[SS_VOLT_N] += periods


@_exact
def update(ss: np.ndarray, ns: np.ndarray, sk: np.ndarray, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray,
           esw: np.ndarray, rc: np.ndarray, has_vel: bool, vel_left: float, vel_right: float, has_effort: bool,
           effort_left: float, effort_right: float, v_ref: float, w_ref: float, has_stamp: bool, stamp_ns: int,
           pos_left: float, pos_right: float) -> bool:
    """One sample (see the module docstring and `Estimator.update`); False: not used."""
    have = ss[SS_HAVE] != 0.0
    if not has_stamp:
        stamp_ns = ns[NS_LAST] + ns[NS_PERIOD] if have else 0
    t_new, period_new, dt = 0.0, ss[SS_PERIOD], 0.0
    if have:
        t_new, period_new = _clock_step(ss[SS_T], ss[SS_PERIOD], (stamp_ns - ns[NS_FIRST]) * 1e-9, sk[SK_ALPHA],
                                        sk[SK_BETA], sk[SK_INV_PERIOD])
        dt = t_new - ss[SS_T]
        if not dt > 0.0:
            ss[SS_REJECTED] += 1.0
            return False
    if not has_vel:
        if not have:
            ns[NS_FIRST] = stamp_ns
            ns[NS_LAST] = stamp_ns
            ss[SS_HAVE] = 1.0
            ss[SS_T], ss[SS_PERIOD] = t_new, period_new
            ss[SS_PREV_VEL], ss[SS_PREV_VEL + 1] = 0.0, 0.0
            ss[SS_PREV_POS], ss[SS_PREV_POS + 1] = pos_left, pos_right
            return False
        vel_left = (pos_left - ss[SS_PREV_POS]) / dt
        vel_right = (pos_right - ss[SS_PREV_POS + 1]) / dt
    tau_mean = not has_effort
    if tau_mean:
        n = ss[SS_VOLT_N]
        if have and n == 0:
            ss[SS_REJECTED] += 1.0
            return False
        e_l, e_r = 0.0, 0.0
        if n:
            e_l, e_r = ss[SS_VOLT] / n, ss[SS_VOLT + 1] / n
        effort_left = sk[SK_TORQUE_PER_A] * (e_l - sk[SK_EMF] * (0.5 * (ss[SS_PREV_VEL] + vel_left))) / sk[SK_RESISTANCE]
        effort_right = (sk[SK_TORQUE_PER_A] * (e_r - sk[SK_EMF] * (0.5 * (ss[SS_PREV_VEL + 1] + vel_right)))
                        / sk[SK_RESISTANCE])
    r, sep, k_l, k_r = sk[SK_R], sk[SK_SEP], sk[SK_K_L], sk[SK_K_R]
    v = 0.5 * r * (k_r * vel_right + k_l * vel_left)  # inverse of eq. (7), per-wheel radii r k
    w = r * (k_r * vel_right - k_l * vel_left) / sep
    effort_left, effort_right = effort_left / k_l, effort_right / k_r  # torques at the nominal radius r
    tau_sum, tau_diff = effort_right + effort_left, effort_right - effort_left
    if sk[SK_ROBUST] != 0.0:
        ok = _robust_update(bs, esv, esw, rc, dt, v, w, tau_sum, tau_diff, v_ref, w_ref, tau_mean)
    else:
        ok = _paper_update(ps, dt, v, w, tau_sum, tau_diff, sk[SK_GAMMA], sk[SK_PERIOD], tau_mean)
    if not ok:
        ss[SS_REJECTED] += 1.0
        return False
    ss[SS_SAMPLES] += 1.0
    if have:
        dt_mean = ss[SS_DT_MEAN]
        ss[SS_DT_MEAN] = dt if not dt_mean > 0.0 else dt_mean + 0.01 * (dt - dt_mean)
        dev = (stamp_ns - ns[NS_LAST]) * 1e-9 - dt  # stamp interval minus recovered interval
        ss[SS_JITTER_VAR] += 0.01 * (0.5 * dev * dev - ss[SS_JITTER_VAR])
    else:
        ns[NS_FIRST] = stamp_ns
    ns[NS_LAST] = stamp_ns
    ss[SS_HAVE] = 1.0
    ss[SS_T], ss[SS_PERIOD] = t_new, period_new
    ss[SS_PREV_VEL], ss[SS_PREV_VEL + 1] = vel_left, vel_right
    ss[SS_PREV_POS], ss[SS_PREV_POS + 1] = pos_left, pos_right
    ss[SS_VOLT], ss[SS_VOLT + 1], ss[SS_VOLT_N] = 0.0, 0.0, 0.0
    ss[SS_VOLTAGE] = 1.0 if tau_mean else 0.0
    return True


@_entry
def update_one(ss: np.ndarray, ns: np.ndarray, sk: np.ndarray, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray,
               esw: np.ndarray, rc: np.ndarray, has_vel: bool, vel_left: float, vel_right: float, has_effort: bool,
               effort_left: float, effort_right: float, v_ref: float, w_ref: float, has_stamp: bool,
               stamp_ns: int, pos_left: float, pos_right: float) -> bool:
    """`update` called from Python (one sample of the live node or the streaming loop)."""
    return update(ss, ns, sk, ps, bs, esv, esw, rc, has_vel, vel_left, vel_right, has_effort, effort_left,
                  effort_right, v_ref, w_ref, has_stamp, stamp_ns, pos_left, pos_right)


@_entry
def run_samples(ss: np.ndarray, ns: np.ndarray, sk: np.ndarray, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray,
                esw: np.ndarray, rc: np.ndarray, cols: np.ndarray, stamps: np.ndarray, start: int, stop: int,
                publish: np.ndarray, snaps: np.ndarray, snap_ss: np.ndarray, rows: np.ndarray) -> tuple[int, int]:
    """Feed samples start..stop-1 of `cols` (rows: vel l/r, effort l/r (NaN, NaN: none), v_ref, w_ref, voltage sums
    l/r, their count) with `stamps` (ns); snapshot the state after each sample at a publish time.

    `publish` = [a sample seen (1/0), next publish stamp, first stamp, publish period, run end] (ns), updated:
    the first sample publishes, then the first at or after each period, and every sample from the run's
    end on (as `replay.estimate.run_estimator` does). Snapshots (estimator state, then SS row) and the sample
    index of each fill `snaps`, `snap_ss`, `rows` until they are full. Returns (next sample, snapshots).
    """
    robust = sk[SK_ROBUST] != 0.0
    n_snap = 0
    i = start
    while i < stop and n_snap < snaps.shape[0]:
        c = cols[i]
        if c[8] != 0.0:
            add_voltage(ss, c[6], c[7], c[8])
        has_effort = not (c[2] != c[2] and c[3] != c[3])
        stamp = stamps[i]
        update(ss, ns, sk, ps, bs, esv, esw, rc, True, c[0], c[1], has_effort, c[2], c[3], c[4], c[5], True, stamp,
               math.nan, math.nan)
        if publish[0] == 0:
            publish[0], publish[1], publish[2] = 1, stamp, stamp
        if stamp >= publish[1] or stamp - publish[2] >= publish[4]:
            out = snaps[n_snap]
            if robust:
                out[: BS_SIZE] = bs
                out[BS_SIZE : BS_SIZE + ES_SNAP] = esv[: ES_SNAP]
                out[BS_SIZE + ES_SNAP : BS_SIZE + 2 * ES_SNAP] = esw[: ES_SNAP]
            else:
                out[: PS_SIZE] = ps
            snap_ss[n_snap] = ss
            rows[n_snap] = i
            n_snap += 1
            while publish[1] <= stamp:
                publish[1] += publish[3]
        i += 1
    return i, n_snap
