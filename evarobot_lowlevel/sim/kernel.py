"""The closed loop at the control period in one compiled function: reference, PI, plant, estimator."""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel, parallel_kernel, prange
from evarobot_lowlevel.control import kernels as ck
from evarobot_lowlevel.estimation import rls
from evarobot_lowlevel.estimation import robust as rb
from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.odometry import OD_X, OD_Y, OD_YAW, odometry_update
from evarobot_lowlevel.trajectory import reference

MODE_PAPER, MODE_ROBUST = 0, 1
# Per-step log columns.
L_POS, L_VEL, L_EFF, L_VOLT, L_CMD, L_REF, L_TRUE, L_ODOM = 0, 2, 4, 6, 8, 10, 13, 18
L_SIZE = 23
# Summary columns (batch mode).
S_SUMSQ, S_MAXERR, S_SAT, S_SIZE = 0, 1, 2, 3


@kernel
def estimator_width(mode: int) -> int:
    """Columns of one estimator snapshot."""
    if mode == MODE_PAPER:
        return rls.PS_SIZE
    return rb.BS_SIZE + 2 * rb.ES_SIZE


@kernel
def _snapshot(out: np.ndarray, mode: int, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray) -> None:
    """Copy the estimator state into one snapshot row."""
    if mode == MODE_PAPER:
        out[: rls.PS_SIZE] = ps
    else:
        out[: rb.BS_SIZE] = bs
        out[rb.BS_SIZE : rb.BS_SIZE + rb.ES_SIZE] = esv
        out[rb.BS_SIZE + rb.ES_SIZE :] = esw


@kernel
def simulate(
    n_steps: int, pcs: np.ndarray, change_steps: np.ndarray, cc: np.ndarray, lc: np.ndarray, tc: np.ndarray,
    dist: np.ndarray, dist_sample_s: float, state: np.ndarray, meas: np.ndarray, cs: np.ndarray,
    mode: int, gamma: float, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray,
    est_every: int, est_log: np.ndarray, step_log: np.ndarray, summary: np.ndarray,
) -> None:
    """Run n_steps periods in place. `step_log` has n_steps+1 rows or 0 (not logged).

    Payload changes: plant constants `pcs[0]` until step `change_steps[0]`, then `pcs[1]`, ... (the
    state, v and w included, is kept, as `Plant.set_payload` does).
    """
    pc = pcs[0]
    seg = 0
    next_change = change_steps[0] if change_steps.shape[0] > 0 else n_steps + 1
    h = pc[mk.PC_H]
    r, sep = pc[mk.PC_R], pc[mk.PC_SEP]
    log_steps = step_log.shape[0] > 0
    od = np.array([state[0], state[1], state[2], meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R]])
    supply = pc[mk.PC_VSUP]
    e_r, e_l = 0.0, 0.0
    # Counters instead of a modulo and a floor-division per step (the loop is latency-bound).
    snap_in = 0
    dist_j = 0
    next_dist_t = dist_sample_s
    for k in range(n_steps + 1):
        if k == next_change:
            seg += 1
            pc = pcs[seg]
            next_change = change_steps[seg] if seg < change_steps.shape[0] else n_steps + 1
        t = k * h
        xr, yr, yawr, vr, wr = reference(t, tc)
        vel_l, vel_r = meas[mk.MEAS_VEL_L], meas[mk.MEAS_VEL_R]
        eff_l, eff_r = meas[mk.MEAS_EFF_L], meas[mk.MEAS_EFF_R]
        # Estimator: one update per sample, from what the sensors report and the reference.
        v_m = 0.5 * r * (vel_r + vel_l)
        w_m = r * (vel_r - vel_l) / sep
        if mode == MODE_PAPER:
            rls.paper_update(ps, v_m, w_m, eff_r + eff_l, eff_r - eff_l, gamma)
        else:
            rb.robust_update(bs, esv, esw, rc, v_m, w_m, eff_r + eff_l, eff_r - eff_l, vr, wr)
        if snap_in == 0:
            _snapshot(est_log[k // est_every], mode, ps, bs, esv, esw)
            snap_in = est_every
        snap_in -= 1
        if log_steps:  # wheel odometry is only needed for the step log
            odometry_update(od, meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R], r, sep)
        ex, ey = state[0] - xr, state[1] - yr
        err2 = ex * ex + ey * ey
        summary[S_SUMSQ] += err2
        if err2 > summary[S_MAXERR]:
            summary[S_MAXERR] = err2  # squared until the end
        if k < n_steps:
            cmd_r, cmd_l, _, _ = ck.control_step(vr, wr, vel_r, vel_l, cs, cc, lc)
            w_r, w_l = mk.wheel_speeds(state[3], state[4], pc)
            e_r = mk.applied_voltage(cmd_r, w_r, pc)
            e_l = mk.applied_voltage(cmd_l, w_l, pc)
            if abs(e_r) >= supply * 0.999 or abs(e_l) >= supply * 0.999:
                summary[S_SAT] += 1.0
        if log_steps:
            row = step_log[k]
            row[L_POS], row[L_POS + 1] = meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R]
            row[L_VEL], row[L_VEL + 1] = vel_l, vel_r
            row[L_EFF], row[L_EFF + 1] = eff_l, eff_r
            row[L_VOLT], row[L_VOLT + 1] = e_l, e_r
            row[L_CMD], row[L_CMD + 1] = vr, wr
            row[L_REF], row[L_REF + 1], row[L_REF + 2] = xr, yr, yawr
            for i in range(5):
                row[L_TRUE + i] = state[i]
            row[L_ODOM], row[L_ODOM + 1], row[L_ODOM + 2] = od[OD_X], od[OD_Y], od[OD_YAW]
            row[L_ODOM + 3], row[L_ODOM + 4] = v_m, w_m
        if k < n_steps:
            while t >= next_dist_t - 1e-9 * dist_sample_s:  # held sample j covers [j Ts, (j+1) Ts)
                dist_j += 1
                next_dist_t = (dist_j + 1) * dist_sample_s
            mk.plant_step(state, e_r, e_l, dist[dist_j, 0], dist[dist_j, 1], pc)
            mk.measure(state, meas, pc)
    summary[S_MAXERR] = math.sqrt(summary[S_MAXERR])


@parallel_kernel
def simulate_batch(
    n_steps: int, pcs: np.ndarray, change_steps: np.ndarray, cc: np.ndarray, lc: np.ndarray, tc: np.ndarray,
    dist: np.ndarray, dist_sample_s: float, state: np.ndarray, meas: np.ndarray, cs: np.ndarray,
    mode: int, gamma: float, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray,
    est_every: int, est_log: np.ndarray, summary: np.ndarray,
) -> None:
    """Many independent robots (first axis of every per-robot array), in parallel, without step logs."""
    empty = np.zeros((0, L_SIZE))
    for i in prange(state.shape[0]):
        simulate(n_steps, pcs[i], change_steps[i], cc, lc, tc, dist[i], dist_sample_s, state[i], meas[i], cs[i],
                 mode, gamma, ps[i], bs[i], esv[i], esw[i], rc, est_every, est_log[i], empty, summary[i])
