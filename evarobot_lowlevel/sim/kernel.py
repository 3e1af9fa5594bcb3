"""The closed loop at the control period in one compiled function: reference, PI, plant, estimator.

Over 300 lines: a third of them the five tables of the loop's arrays (log, summary, joint_states, loop
state) and the constants generated from them.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import cold_kernel, inline_kernel, kernel, parallel_kernel, prange, prange_body_kernel
from evarobot_lowlevel.control import kernels as ck
from evarobot_lowlevel.estimation.paper import PS_SIZE, paper_update
from evarobot_lowlevel.estimation.robust.estimator import robust_update
from evarobot_lowlevel.estimation.robust.layout import BS_SIZE, ES_SNAP
from evarobot_lowlevel.estimation.stamps import clock_step
from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.dynamics import ST_V, ST_W, ST_X, ST_Y, ST_YAW
from evarobot_lowlevel.model.odometry import (
    OD_PREV_L,
    OD_PREV_R,
    OD_SIZE,
    OD_X,
    OD_Y,
    OD_YAW,
    ODOMETRY,
    odometry_update,
)
from evarobot_lowlevel.sim.feed import EM_EVERY, EM_ON, EO_SIZE, OUTPUT, excitation_gate, feed_adaptive
from evarobot_lowlevel.state_layouts import Layout
from evarobot_lowlevel.trajectory import TC_SIZE, reference
from evarobot_lowlevel.trajectory.excitation import XC_MODE, excite

MODE_PAPER, MODE_ROBUST = 0, 1
# Per-step log columns ([left, right] pairs).
STEP_LOG = Layout('L_', (
    ('L_POS', 2, 'encoder positions (rad)'),
    ('L_VEL', 2, 'wheel speeds as the driver reports them (rad/s)'),
    ('L_EFF', 2, 'efforts (N m)'),
    ('L_VOLT', 2, 'applied voltages (V)'),
    ('L_CMD', 2, 'commanded v (m/s), w (rad/s)'),
    ('L_REF', 3, 'reference x, y, yaw'),
    ('L_TRUE', 5, 'true x, y, yaw, v, w of P'),
    ('L_ODOM', 5, 'wheel odometry x, y, yaw, v, w of P'),
    ('L_GATE', 1, "the excitation's gate"),
))
# Summary columns (batch mode).
SUMMARY = Layout('S_', (
    ('S_SUMSQ', 1, 'tracking error squared, summed (m^2)'),
    ('S_MAXERR', 1, 'its maximum (m)'),
    ('S_SAT', 1, 'saturated steps'),
    ('S_EXC_STEPS', 1, "steps with the excitation's gate over 0.5"),
    ('S_EXC_SUMSQ', 1, 'tracking error squared summed over them (m^2)'),
    ('S_GATE_SUM', 1, 'the gate summed'),
))
# joint_states constants.
JOINT_CONSTANTS = Layout('JC_', (
    ('JC_PERIOD', 1, 'nominal sample period (s)'),
    ('JC_EFFORT', 1, 'effort published (1) or not (0)'),
    ('JC_TAU_PER_V', 1, "torque per volt of the motor model (eq. 1-3, for no effort)"),
    ('JC_TAU_PER_RAD_S', 1, 'torque per wheel speed of the motor model'),
    ('JC_H_MODEL', 1, "the estimator model's nominal period (s)"),
    ('JC_ALPHA', 1, 'gain of its stamp clock tracker (estimation.stamps)'),
    ('JC_BETA', 1, 'the other gain of the clock tracker'),
))
# Per-sample joint_states log columns ([left, right] pairs).
JOINT_LOG = Layout('J_', (
    ('J_STAMP', 1, 'stamp (s)'),
    ('J_POS', 2, 'position (rad)'),
    ('J_VEL', 2, 'velocity (rad/s)'),
    ('J_EFF', 2, 'effort (N m)'),
    ('J_VOLT', 2, 'mean voltage since the previous sample (V)'),
))
# Loop state carried between steps (a resumable run, `simulate(k_start, k_stop)`).
LOOP = Layout('LP_', (
    ('LP_SEG', 1, 'payload segment'),
    ('LP_NEXT_CHANGE', 1, 'step of the next change'),
    ('LP_OD', ODOMETRY.size, 'wheel odometry (OD_*)'),
    ('LP_E_R', 1, 'last applied voltage, right (V)'),
    ('LP_E_L', 1, 'last applied voltage, left (V)'),
    ('LP_JS_J', 1, 'joint_states sampler: next sample'),
    ('LP_JS_NEXT', 1, 'joint_states sampler: its step'),
    ('LP_HAVE_SAMPLE', 1, "estimator's clock tracker: a sample taken yet"),
    ('LP_FIRST_STAMP', 1, 'clock tracker: first stamp (s)'),
    ('LP_T_HAT', 1, 'clock tracker: time estimate (s)'),
    ('LP_PERIOD_HAT', 1, 'clock tracker: period estimate (s)'),
    ('LP_PREV_VEL_L', 1, 'left wheel speed of the last used sample (rad/s)'),
    ('LP_PREV_VEL_R', 1, 'right wheel speed of the last used sample (rad/s)'),
    ('LP_ACC_L', 1, 'left voltage summed since it (V)'),
    ('LP_ACC_R', 1, 'right voltage summed since it (V)'),
    ('LP_ACC_N', 1, 'periods summed'),
    ('LP_SNAP_IN', 1, 'the snapshot countdown'),
    ('LP_DIST_J', 1, 'the disturbance sample index'),
    ('LP_NEXT_DIST_T', 1, 'time of the next disturbance sample (s)'),
    ('LP_FEED', OUTPUT.size, "the adaptive feed's scratch (EO_*)"),
    ('LP_GATE', 1, "the excitation's gate"),
    ('LP_EXC_WANT', 1, "the estimate's excitation wish and its rule (feed.WISH_*)"),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
L_POS = 0  # 2 slots: encoder positions (rad)
L_VEL = 2  # 2 slots: wheel speeds as the driver reports them (rad/s)
L_EFF = 4  # 2 slots: efforts (N m)
L_VOLT = 6  # 2 slots: applied voltages (V)
L_CMD = 8  # 2 slots: commanded v (m/s), w (rad/s)
L_REF = 10  # 3 slots: reference x, y, yaw
L_TRUE = 13  # 5 slots: true x, y, yaw, v, w of P
L_ODOM = 18  # 5 slots: wheel odometry x, y, yaw, v, w of P
L_GATE = 23  # 1 slot: the excitation's gate
L_SIZE = 24
S_SUMSQ = 0  # 1 slot: tracking error squared, summed (m^2)
S_MAXERR = 1  # 1 slot: its maximum (m)
S_SAT = 2  # 1 slot: saturated steps
S_EXC_STEPS = 3  # 1 slot: steps with the excitation's gate over 0.5
S_EXC_SUMSQ = 4  # 1 slot: tracking error squared summed over them (m^2)
S_GATE_SUM = 5  # 1 slot: the gate summed
S_SIZE = 6
JC_PERIOD = 0  # 1 slot: nominal sample period (s)
JC_EFFORT = 1  # 1 slot: effort published (1) or not (0)
JC_TAU_PER_V = 2  # 1 slot: torque per volt of the motor model (eq. 1-3, for no effort)
JC_TAU_PER_RAD_S = 3  # 1 slot: torque per wheel speed of the motor model
JC_H_MODEL = 4  # 1 slot: the estimator model's nominal period (s)
JC_ALPHA = 5  # 1 slot: gain of its stamp clock tracker (estimation.stamps)
JC_BETA = 6  # 1 slot: the other gain of the clock tracker
JC_SIZE = 7
J_STAMP = 0  # 1 slot: stamp (s)
J_POS = 1  # 2 slots: position (rad)
J_VEL = 3  # 2 slots: velocity (rad/s)
J_EFF = 5  # 2 slots: effort (N m)
J_VOLT = 7  # 2 slots: mean voltage since the previous sample (V)
J_SIZE = 9
LP_SEG = 0  # 1 slot: payload segment
LP_NEXT_CHANGE = 1  # 1 slot: step of the next change
LP_OD = 2  # 5 slots: wheel odometry (OD_*)
LP_E_R = 7  # 1 slot: last applied voltage, right (V)
LP_E_L = 8  # 1 slot: last applied voltage, left (V)
LP_JS_J = 9  # 1 slot: joint_states sampler: next sample
LP_JS_NEXT = 10  # 1 slot: joint_states sampler: its step
LP_HAVE_SAMPLE = 11  # 1 slot: estimator's clock tracker: a sample taken yet
LP_FIRST_STAMP = 12  # 1 slot: clock tracker: first stamp (s)
LP_T_HAT = 13  # 1 slot: clock tracker: time estimate (s)
LP_PERIOD_HAT = 14  # 1 slot: clock tracker: period estimate (s)
LP_PREV_VEL_L = 15  # 1 slot: left wheel speed of the last used sample (rad/s)
LP_PREV_VEL_R = 16  # 1 slot: right wheel speed of the last used sample (rad/s)
LP_ACC_L = 17  # 1 slot: left voltage summed since it (V)
LP_ACC_R = 18  # 1 slot: right voltage summed since it (V)
LP_ACC_N = 19  # 1 slot: periods summed
LP_SNAP_IN = 20  # 1 slot: the snapshot countdown
LP_DIST_J = 21  # 1 slot: the disturbance sample index
LP_NEXT_DIST_T = 22  # 1 slot: time of the next disturbance sample (s)
LP_FEED = 23  # 8 slots: the adaptive feed's scratch (EO_*)
LP_GATE = 31  # 1 slot: the excitation's gate
LP_EXC_WANT = 32  # 1 slot: the estimate's excitation wish and its rule (feed.WISH_*)
LP_SIZE = 33
# --- end of generated ---


@kernel
def estimator_width(mode: int) -> int:
    """Columns of one estimator snapshot."""
    if mode == MODE_PAPER:
        return PS_SIZE
    return BS_SIZE + 2 * ES_SNAP


@kernel
def _snapshot(out: np.ndarray, mode: int, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray) -> None:
    """Copy the estimator state into one snapshot row."""
    if mode == MODE_PAPER:
        out[: PS_SIZE] = ps
    else:
        out[: BS_SIZE] = bs
        out[BS_SIZE : BS_SIZE + ES_SNAP] = esv[: ES_SNAP]
        out[BS_SIZE + ES_SNAP :] = esw[: ES_SNAP]


@kernel
def init_loop(loop: np.ndarray, n_steps: int, change_steps: np.ndarray, state: np.ndarray, meas: np.ndarray,
              dist_sample_s: float, jc: np.ndarray) -> None:
    """The loop state before step 0 (layout LP_* above): first payload segment, odometry at the start pose."""
    loop[:] = 0.0
    loop[LP_NEXT_CHANGE] = change_steps[0] if change_steps.shape[0] > 0 else n_steps + 1
    loop[LP_OD + OD_X], loop[LP_OD + OD_Y], loop[LP_OD + OD_YAW] = state[ST_X], state[ST_Y], state[ST_YAW]
    loop[LP_OD + OD_PREV_L], loop[LP_OD + OD_PREV_R] = meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R]
    loop[LP_PERIOD_HAT] = jc[JC_H_MODEL]
    loop[LP_NEXT_DIST_T] = dist_sample_s


@inline_kernel  # inlined into the offline loop's `simulate` and batch mode's `simulate_robot`
def simulate_steps(
    steps: tuple[int, int, int], pcs: np.ndarray, change_steps: np.ndarray, cc: np.ndarray,
    lc: np.ndarray, tc: np.ndarray, dist: np.ndarray, dist_sample_s: float, state: np.ndarray, meas: np.ndarray,
    ds: np.ndarray, cs: np.ndarray, jc: np.ndarray, jitter: np.ndarray,
    mode: int, gamma: float, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray,
    est_every: int, est_log: np.ndarray, step_log: np.ndarray, js_log: np.ndarray, summary: np.ndarray,
    fa: np.ndarray, fac: np.ndarray, em: np.ndarray, loop: np.ndarray,
) -> None:
    """Run steps k_start <= k < k_stop of an n_steps-period run in place (all of it: 0, n_steps + 1);
    `steps` = (n_steps, k_start, k_stop).

    Inlined into `simulate` (the offline loop, in pieces, with its logs) and `simulate_robot` (batch
    mode's robot, whole, without). One tuple for the three step counts keeps the call under 31
    arguments, beyond which Python passes them as *args, which numba cannot inline.

    Resumable: everything the loop carries from one step to the next lives in the state arrays (`loop`,
    layout LP_*, set up by `init_loop`), so runs in consecutive ranges give bit for bit what one call
    gives. `step_log` has n_steps+1 rows or 0 (not logged), `js_log` one row per joint_states sample or
    0; both are indexed by absolute step / sample, as est_log by absolute snapshot. summary[S_MAXERR]
    holds the squared maximum until the range that ends the run.

    Plant, driver (encoder speed) and PI run every period h; joint_states are sampled at step
    round(j T / h) for sample j (T = jc[JC_PERIOD]), stamped t + jitter[j], and fed to the estimator
    with the interval between their times recovered from the stamps (estimation.stamps). Without effort
    the torque is formed from the mean applied voltage since the previous sample and the mean reported
    wheel speed (EstimatorModel.torque_from_voltage).

    Payload changes: plant constants `pcs[0]` until step `change_steps[0]`, then `pcs[1]`, ... (the
    state, v and w included, is kept, as `Plant.set_payload` does).

    fa, fac, em: adaptive feedforward state, its constants and the estimate feed (sim/feed.py).

    Excitation (trajectory/excitation.py): its constants follow the reference's in `tc` (from TC_SIZE);
    with a gate above 0 (sim/feed.py `excitation_gate`) it is added to v_ref and w_ref, for the
    controller and for the reference the estimator pairs with a sample alike. Off, nothing is computed.
    """
    n_steps, k_start, k_stop = steps
    k_stop = min(k_stop, n_steps + 1)
    h = pcs[0][mk.PC_H]
    r, sep = pcs[0][mk.PC_R_MODEL], pcs[0][mk.PC_SEP_MODEL]  # odometry and measured (v, w): the model's
    k_l, k_r = pcs[0][mk.PC_K_L_MODEL], pcs[0][mk.PC_K_R_MODEL]  # its wheels' radii are r k_l, r k_r
    supply = pcs[0][mk.PC_VSUP]
    seg = int(loop[LP_SEG])
    pc = pcs[seg]
    next_change = int(loop[LP_NEXT_CHANGE])
    log_steps = step_log.shape[0] > 0
    log_js = js_log.shape[0] > 0
    od = loop[LP_OD : LP_OD + OD_SIZE].copy()  # local copies (stored back at the end): no aliasing in the loop
    e_r, e_l = loop[LP_E_R], loop[LP_E_L]
    js_period, effort = jc[JC_PERIOD], jc[JC_EFFORT] > 0.0
    tau_per_v, tau_per_w, h_model = jc[JC_TAU_PER_V], jc[JC_TAU_PER_RAD_S], jc[JC_H_MODEL]
    js_j = int(loop[LP_JS_J])
    js_next = int(loop[LP_JS_NEXT])
    have_sample = loop[LP_HAVE_SAMPLE] != 0.0
    first_stamp, t_hat, period_hat = loop[LP_FIRST_STAMP], loop[LP_T_HAT], loop[LP_PERIOD_HAT]
    alpha, beta = jc[JC_ALPHA], jc[JC_BETA]
    inv_nominal = 1.0 / h_model
    js_ratio = js_period / h  # sample j at step round(j * js_ratio)
    prev_vel_l, prev_vel_r = loop[LP_PREV_VEL_L], loop[LP_PREV_VEL_R]
    acc_l, acc_r, acc_n = loop[LP_ACC_L], loop[LP_ACC_R], int(loop[LP_ACC_N])
    # Counters instead of a modulo and a floor-division per step (the loop is latency-bound).
    snap_in = int(loop[LP_SNAP_IN])
    dist_j = int(loop[LP_DIST_J])
    next_dist_t = loop[LP_NEXT_DIST_T]
    adaptive = em[EM_ON] != 0.0
    feed_every = int(em[EM_EVERY])
    feed_out = loop[LP_FEED : LP_FEED + EO_SIZE].copy()
    xc = tc[TC_SIZE:]
    excitation = xc.shape[0] > 0 and xc[XC_MODE] != 0.0
    gate, exc_want = loop[LP_GATE], loop[LP_EXC_WANT]
    exc_work = np.empty(EO_SIZE)
    for k in range(k_start, k_stop):
        if k == next_change:
            seg += 1
            pc = pcs[seg]
            next_change = change_steps[seg] if seg < change_steps.shape[0] else n_steps + 1
        t = k * h
        xr, yr, yawr, vr, wr = reference(t, tc)
        if excitation:
            gate, exc_want = excitation_gate(k, gate, exc_want, xc, mode == MODE_PAPER, ps, bs, esv, esw, rc, em,
                                             exc_work)
            if gate > 0.0:
                vr, wr = excite(t, vr, wr, gate, xc)
        vel_l, vel_r = meas[mk.MEAS_VEL_L], meas[mk.MEAS_VEL_R]
        eff_l, eff_r = meas[mk.MEAS_EFF_L], meas[mk.MEAS_EFF_R]
        v_m = 0.5 * r * (k_r * vel_r + k_l * vel_l)
        w_m = r * (k_r * vel_r - k_l * vel_l) / sep
        if k == js_next:
            # Estimator: one update per joint_states sample, from what it carries and the reference.
            stamp = t + jitter[js_j]
            vr_s, wr_s = vr, wr
            if stamp != t:  # the cmd_vel of the stamp, as estimator_node pairs them
                t_s = max(math.floor(stamp / h + 1e-9), 0.0) * h
                _, _, _, vr_s, wr_s = reference(t_s, tc)
                if gate > 0.0:
                    vr_s, wr_s = excite(t_s, vr_s, wr_s, gate, xc)
            if effort:
                tau_l, tau_r = eff_l, eff_r
            else:
                n_acc = max(acc_n, 1)
                tau_l = tau_per_v * acc_l / n_acc - tau_per_w * 0.5 * (prev_vel_l + vel_l)
                tau_r = tau_per_v * acc_r / n_acc - tau_per_w * 0.5 * (prev_vel_r + vel_r)
            tau_l, tau_r = tau_l / k_l, tau_r / k_r  # torques at the nominal radius r (the estimator's model)
            if have_sample:
                t_new, period_new = clock_step(t_hat, period_hat, stamp - first_stamp, alpha, beta, inv_nominal)
            else:
                first_stamp, t_new, period_new = stamp, 0.0, period_hat
            dt = t_new - t_hat
            if not have_sample or dt > 0.0:
                if mode == MODE_PAPER:
                    ok = paper_update(ps, dt, v_m, w_m, tau_r + tau_l, tau_r - tau_l, gamma, h_model, not effort)
                else:
                    ok = robust_update(bs, esv, esw, rc, dt, v_m, w_m, tau_r + tau_l, tau_r - tau_l,
                                          vr_s, wr_s, not effort)
                if ok:
                    have_sample = True
                    t_hat, period_hat = t_new, period_new
                    prev_vel_l, prev_vel_r = vel_l, vel_r
                    if log_js:
                        row = js_log[js_j]
                        row[J_VOLT], row[J_VOLT + 1] = acc_l / max(acc_n, 1), acc_r / max(acc_n, 1)
                    acc_l, acc_r, acc_n = 0.0, 0.0, 0
            if log_js:
                row = js_log[js_j]
                row[J_STAMP] = stamp
                row[J_POS], row[J_POS + 1] = meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R]
                row[J_VEL], row[J_VEL + 1] = vel_l, vel_r
                row[J_EFF], row[J_EFF + 1] = eff_l, eff_r
            js_j += 1
            js_next = int(round(js_j * js_ratio))
        if snap_in == 0:
            _snapshot(est_log[k // est_every], mode, ps, bs, esv, esw)
            snap_in = est_every
        snap_in -= 1
        if log_steps:  # wheel odometry is only needed for the step log
            odometry_update(od, meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R], r, sep, k_l, k_r)
        ex, ey = state[ST_X] - xr, state[ST_Y] - yr
        err2 = ex * ex + ey * ey
        summary[S_SUMSQ] += err2
        if err2 > summary[S_MAXERR]:
            summary[S_MAXERR] = err2  # squared until the end
        if excitation:
            summary[S_GATE_SUM] += gate
            if gate > 0.5:
                summary[S_EXC_STEPS] += 1.0
                summary[S_EXC_SUMSQ] += err2
        if k < n_steps:
            cmd_r, cmd_l, _, _ = ck.control_step(vr, wr, vel_r, vel_l, cs, cc, lc)
            w_r, w_l = mk.wheel_speeds(state[ST_V], state[ST_W], pc)
            e_r = mk.applied_voltage(cmd_r, w_r, pc)
            e_l = mk.applied_voltage(cmd_l, w_l, pc)
            acc_l += e_l
            acc_r += e_r
            acc_n += 1
            if abs(e_r) >= supply * 0.999 or abs(e_l) >= supply * 0.999:
                summary[S_SAT] += 1.0
        # The estimate of sample k reaches the controller for step k + 1, as on the live graph; the rate
        # is tested here: a call on every step (not inlined) made adaptive runs about 20 % slower.
        if adaptive and k % feed_every == 0:
            feed_adaptive(k, mode == MODE_PAPER, ps, bs, esv, esw, rc, em, fa, fac, cs, feed_out)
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
            row[L_GATE] = gate
        if k < n_steps:
            while t >= next_dist_t - 1e-9 * dist_sample_s:  # held sample j covers [j Ts, (j+1) Ts)
                dist_j += 1
                next_dist_t = (dist_j + 1) * dist_sample_s
            mk.plant_step(state, e_r, e_l, dist[dist_j, 0], dist[dist_j, 1], pc)
            mk.measure(state, meas, ds, pc, t)
    loop[LP_OD : LP_OD + OD_SIZE] = od
    loop[LP_FEED : LP_FEED + EO_SIZE] = feed_out
    loop[LP_SEG], loop[LP_NEXT_CHANGE] = seg, next_change
    loop[LP_E_R], loop[LP_E_L] = e_r, e_l
    loop[LP_JS_J], loop[LP_JS_NEXT] = js_j, js_next
    loop[LP_HAVE_SAMPLE] = 1.0 if have_sample else 0.0
    loop[LP_FIRST_STAMP], loop[LP_T_HAT], loop[LP_PERIOD_HAT] = first_stamp, t_hat, period_hat
    loop[LP_PREV_VEL_L], loop[LP_PREV_VEL_R] = prev_vel_l, prev_vel_r
    loop[LP_ACC_L], loop[LP_ACC_R], loop[LP_ACC_N] = acc_l, acc_r, acc_n
    loop[LP_SNAP_IN], loop[LP_DIST_J], loop[LP_NEXT_DIST_T] = snap_in, dist_j, next_dist_t
    loop[LP_GATE], loop[LP_EXC_WANT] = gate, exc_want
    if k_start < k_stop and k_stop == n_steps + 1:
        summary[S_MAXERR] = math.sqrt(summary[S_MAXERR])


@cold_kernel  # an entry point (called once per piece of a run)
def simulate(
    n_steps: int, k_start: int, k_stop: int, pcs: np.ndarray, change_steps: np.ndarray, cc: np.ndarray,
    lc: np.ndarray, tc: np.ndarray, dist: np.ndarray, dist_sample_s: float, state: np.ndarray, meas: np.ndarray,
    ds: np.ndarray, cs: np.ndarray, jc: np.ndarray, jitter: np.ndarray,
    mode: int, gamma: float, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray,
    est_every: int, est_log: np.ndarray, step_log: np.ndarray, js_log: np.ndarray, summary: np.ndarray,
    fa: np.ndarray, fac: np.ndarray, em: np.ndarray, loop: np.ndarray,
) -> None:
    """`simulate_steps` as a function of its own: steps k_start <= k < k_stop of one run (see there)."""
    simulate_steps((n_steps, k_start, k_stop), pcs, change_steps, cc, lc, tc, dist, dist_sample_s, state, meas, ds,
                   cs, jc, jitter, mode, gamma, ps, bs, esv, esw, rc, est_every, est_log, step_log, js_log,
                   summary, fa, fac, em, loop)


@prange_body_kernel  # batch mode's per-robot entry (its prange loop calls it)
def simulate_robot(
    n_steps: int, pcs: np.ndarray, change_steps: np.ndarray, cc: np.ndarray, lc: np.ndarray, tc: np.ndarray,
    dist: np.ndarray, dist_sample_s: float, state: np.ndarray, meas: np.ndarray, ds: np.ndarray, cs: np.ndarray,
    jc: np.ndarray, jitter: np.ndarray,
    mode: int, gamma: float, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray,
    est_every: int, est_log: np.ndarray, summary: np.ndarray, fa: np.ndarray, fac: np.ndarray, em: np.ndarray,
) -> None:
    """A whole run of one robot without step logs: `simulate_steps` inlined with its logs empty.

    A function of its own, not inlined into `simulate_batch`, so numba's parallel passes never see the
    loop (they took half of the first batch call's compile). The empty logs are made here, so the
    compiler drops the logging and the step-log odometry: calling `simulate` with empty logs instead
    made batch mode about 10 % slower (docs/performance.md, "First run").
    """
    loop = np.zeros(LP_SIZE)
    init_loop(loop, n_steps, change_steps, state, meas, dist_sample_s, jc)
    simulate_steps((n_steps, 0, n_steps + 1), pcs, change_steps, cc, lc, tc, dist, dist_sample_s, state, meas, ds,
                   cs, jc, jitter, mode, gamma, ps, bs, esv, esw, rc, est_every, est_log, np.zeros((0, L_SIZE)),
                   np.zeros((0, J_SIZE)), summary, fa, fac, em, loop)


@parallel_kernel
def simulate_batch(
    n_steps: int, pcs: np.ndarray, change_steps: np.ndarray, cc: np.ndarray, lc: np.ndarray, tc: np.ndarray,
    dist: np.ndarray, dist_sample_s: float, state: np.ndarray, meas: np.ndarray, ds: np.ndarray, cs: np.ndarray,
    jc: np.ndarray, jitter: np.ndarray,
    mode: int, gamma: float, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray, rc: np.ndarray,
    est_every: int, est_log: np.ndarray, summary: np.ndarray, fa: np.ndarray, fac: np.ndarray, em: np.ndarray,
) -> None:
    """Many independent robots (first axis of every per-robot array), in parallel, without step logs."""
    for i in prange(state.shape[0]):
        simulate_robot(n_steps, pcs[i], change_steps[i], cc, lc, tc, dist[i], dist_sample_s, state[i], meas[i], ds[i],
                       cs[i], jc, jitter[i], mode, gamma, ps[i], bs[i], esv[i], esw[i], rc, est_every, est_log[i],
                       summary[i], fa[i], fac, em)
