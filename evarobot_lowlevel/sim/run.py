"""Offline runs: set up the kernel's arrays from a Scenario, run, and turn the result into a SimLog."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.control.controller import (
    adaptive_constants,
    controller_constants,
    initial_controller_state,
    limiter_constants,
)
from evarobot_lowlevel.control.feedforward import initial_adaptive_state
from evarobot_lowlevel.estimation.estimator import EstimatorState, candidate_rows, excitation, physical
from evarobot_lowlevel.estimation.extract import Physical, is_physical, sanitise
from evarobot_lowlevel.estimation.model import EstimatorModel, robust_constants
from evarobot_lowlevel.estimation.paper import PS_E_V, PS_E_W
from evarobot_lowlevel.estimation.params import EstimatorParams
from evarobot_lowlevel.estimation.robust.layout import BS_CHANGES, BS_E_V, BS_E_W
from evarobot_lowlevel.estimation.stamps import clock_gains
from evarobot_lowlevel.estimation.wish import excitation_wish
from evarobot_lowlevel.model.disturbance import DisturbanceSource
from evarobot_lowlevel.model.dynamics import steady_state_voltages
from evarobot_lowlevel.model.encoder import stamp_jitter_ns
from evarobot_lowlevel.model.params import payload_changes
from evarobot_lowlevel.model.plant import initial_measurement, initial_state, plant_constants
from evarobot_lowlevel.sim import kernel as sk
from evarobot_lowlevel.sim.feed import estimate_model
from evarobot_lowlevel.sim.log import EstimateLog, SimLog, TrueInertia
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.trajectory import reference
from evarobot_lowlevel.sim.wish import auto_constants
from evarobot_lowlevel.trajectory.scaling import Feasibility, scaled_trajectory

Array = NDArray[np.float64]


@dataclasses.dataclass
class Prepared:
    """Everything the kernel needs for one robot."""

    steps: int
    pc: Array  # plant constants of every payload segment (rows), the first from the start
    change_steps: NDArray[np.int64]  # step at which each later row takes over
    truth: list[TrueInertia]
    cc: Array
    lc: Array
    tc: Array
    dist: Array
    dist_sample_s: float
    state: Array
    meas: Array
    ds: Array
    cs: Array
    jc: Array
    jitter: Array
    est: EstimatorState
    est_every: int
    fa: Array  # adaptive feedforward state, its constants, the estimate feed (sim/feed.py)
    fac: Array
    em: Array
    reference_check: Feasibility


def prepare(scenario: Scenario) -> Prepared:
    """Arrays for one run: the robot starts on the reference, at the PI's equilibrium (bumpless)."""
    period = scenario.sim.control_period_s
    steps = int(round(scenario.sim.duration_s / period))
    plant = scenario.plant()
    traj, check = scaled_trajectory(scenario)
    tc = np.concatenate([traj.tc, auto_constants(scenario)])
    x0, y0, yaw0, v0, w0 = reference(0.0, tc)
    state = initial_state(plant, x0, y0, yaw0, v0, w0)
    pc, change_steps, truth = payload_schedule(scenario, steps)
    ctrl = scenario.controller_params()
    cs = initial_controller_state(ctrl, v0, w0, steady_state_voltages(v0, w0, plant.body()))
    est_every = max(1, int(round(1.0 / (scenario.estimator.publish_rate_hz * period))))
    fac = adaptive_constants(ctrl)
    adaptive = scenario.controller.feedforward == 'adaptive'
    meas, ds = initial_measurement(state, pc[0])
    return Prepared(
        steps=steps, pc=pc, change_steps=change_steps, truth=truth, cc=controller_constants(ctrl),
        lc=limiter_constants(scenario.limits), tc=tc,
        dist=DisturbanceSource(scenario.disturbance).for_duration(scenario.sim.duration_s),
        dist_sample_s=scenario.disturbance.sample_time_s, state=state, meas=meas, ds=ds, cs=cs,
        jc=joint_states_constants(scenario), jitter=jitter_s(scenario, steps),
        est=EstimatorState(scenario.estimator, scenario.estimator_model()), est_every=est_every,
        fa=initial_adaptive_state(fac), fac=fac, em=estimate_model(scenario.estimator, scenario.estimator_model(),
                                                                   adaptive),
        reference_check=check,
    )


def joint_states_constants(scenario: Scenario) -> Array:
    """The kernel's joint_states constants (layout in sim.kernel)."""
    model = scenario.estimator_model()
    jc = np.zeros(sk.JC_SIZE)
    jc[sk.JC_PERIOD] = scenario.joint_states_period_s()
    jc[sk.JC_EFFORT] = 1.0 if scenario.joint_states.effort else 0.0
    jc[sk.JC_TAU_PER_V] = model.torque_from_voltage(1.0, 0.0)
    jc[sk.JC_TAU_PER_RAD_S] = -model.torque_from_voltage(0.0, 1.0)
    jc[sk.JC_H_MODEL] = model.period_s
    jc[sk.JC_ALPHA], jc[sk.JC_BETA] = clock_gains(scenario.estimator.stamp_filter_s, model.period_s)
    return jc


def joint_states_count(scenario: Scenario, steps: int) -> int:
    """Number of joint_states samples in a run of `steps` periods (sample j at step round(j T / h))."""
    ratio = scenario.joint_states_period_s() / scenario.sim.control_period_s
    j = np.arange(int(steps / ratio) + 3)
    return int(np.sum(np.rint(j * ratio) <= steps))


def jitter_s(scenario: Scenario, steps: int) -> Array:
    """Stamp noise (s, whole ns) of every joint_states sample of a run, plus one spare."""
    count = joint_states_count(scenario, steps) + 1
    return stamp_jitter_ns(scenario.joint_states.stamp_jitter_s, scenario.disturbance.seed, count) / 1e9


def payload_schedule(scenario: Scenario, steps: int) -> tuple[Array, NDArray[np.int64], list[TrueInertia]]:
    """Plant constants per payload segment, the steps the changes happen at, and the truth of each.

    A change at T s happens at step round(T / period); changes after the run are left out, and of
    several at one step the last in the schedule wins.
    """
    period = scenario.sim.control_period_s
    plant = scenario.plant()
    rows = [plant_constants(plant)]
    at_steps: list[int] = []
    props = plant.mass_properties()
    truth = [TrueInertia(0.0, props.mass_kg, props.com_x_m, props.inertia_p_kg_m2, scenario.payload.mass_kg)]
    for t_s, kg in payload_changes(scenario.payload.changes):
        if not t_s / period <= steps + 1:  # after the run (also a time too large for a step number)
            continue
        k = int(round(t_s / period))
        if k > steps:
            continue
        changed = dataclasses.replace(plant, payload=scenario.payload.replace(mass_kg=kg))
        props = changed.mass_properties()
        entry = TrueInertia(k * period, props.mass_kg, props.com_x_m, props.inertia_p_kg_m2, kg)
        if k == 0 or (at_steps and at_steps[-1] == k):
            rows[-1], truth[-1] = plant_constants(changed), entry
            if k == 0:
                truth[-1] = dataclasses.replace(entry, time_s=0.0)
            continue
        rows.append(plant_constants(changed))
        at_steps.append(k)
        truth.append(entry)
    return np.ascontiguousarray(np.stack(rows)), np.array(at_steps, dtype=np.int64), truth


def mode_code(params: EstimatorParams) -> int:
    """Kernel code of the estimator mode."""
    return sk.MODE_PAPER if params.mode == 'paper' else sk.MODE_ROBUST


EXTRA_FIELDS = ('e_v', 'e_w', 'excitation', 'changes', 'candidate', 'mass_drift_share', 'inertia_drift_share',
                'wants_excitation')


def extract_snapshots(params: EstimatorParams, model: EstimatorModel, snaps: Array,
                      last_good: Physical | None = None) -> tuple[Physical, dict]:
    """Physical estimates (sanitised) and the EXTRA_FIELDS (e_v, e_w, excitation, ...) of snapshot rows.

    `last_good`: the sanitised rows before these (rows taken in pieces give what all at once give).
    """
    rc = robust_constants(params, model)
    share = np.zeros((len(snaps), 2))
    phys = physical(params, model, rc, snaps, share)
    if params.mode == 'paper':
        e_v, e_w, changes = snaps[:, PS_E_V], snaps[:, PS_E_W], np.zeros(len(snaps))
    else:
        e_v, e_w, changes = snaps[:, BS_E_V], snaps[:, BS_E_W], snaps[:, BS_CHANGES]
    extra = {
        'e_v': e_v, 'e_w': e_w, 'excitation': excitation(params, rc, snaps), 'changes': changes,
        'candidate': candidate_rows(params, snaps), 'mass_drift_share': share[:, 0],
        'inertia_drift_share': share[:, 1],
    }
    ok = is_physical(phys)
    phys, _ = sanitise(phys, last_good, model)
    target = params.target_payload_std_kg
    extra['wants_excitation'] = np.array([excitation_wish(p, s, target, c > 0.0) for p, s, c in
                                          zip(ok.tolist(), phys.mass_std_kg.tolist(), extra['candidate'].tolist())],
                                         np.float64)
    return phys, extra


def estimate_log(mode: str, time_s: Array, phys: Physical, extra: dict) -> EstimateLog:
    """The EstimateLog of `extract_snapshots`'s output at times `time_s`."""
    return EstimateLog(mode=mode, time_s=time_s, **{f.name: getattr(phys, f.name) for f in dataclasses.fields(Physical)},
                       **{name: extra[name] for name in EXTRA_FIELDS})


class Stepper:
    """One offline run computed in pieces (`advance`), bit for bit the same as one `simulate` call.

    The logs are allocated for the whole run and filled as the steps are computed: `step_log` row k
    once `k_done > k`, `js_log` rows below `js_done`, `est_log` rows below `est_done`.
    """

    def __init__(self, scenario: Scenario, log_steps: bool = True) -> None:
        """Set up the arrays of `scenario` (nothing is simulated yet)."""
        self.scenario = scenario
        self.prep = prep = prepare(scenario)
        self.mode = mode_code(scenario.estimator)
        n_est = prep.steps // prep.est_every + 1
        self.est_log = np.zeros((n_est, sk.estimator_width(self.mode)))
        self.step_log = np.zeros((prep.steps + 1 if log_steps else 0, sk.L_SIZE))
        self.js_log = np.zeros((joint_states_count(scenario, prep.steps) if log_steps else 0, sk.J_SIZE))
        self.summary = np.zeros(sk.S_SIZE)
        self.loop = np.zeros(sk.LP_SIZE)
        sk.init_loop(self.loop, prep.steps, prep.change_steps, prep.state, prep.meas, prep.dist_sample_s, prep.jc)
        self.k_done = 0

    @property
    def steps(self) -> int:
        """Control periods of the run (it has steps + 1 samples, 0..steps)."""
        return self.prep.steps

    @property
    def finished(self) -> bool:
        """Whether every step has been computed."""
        return self.k_done > self.prep.steps

    @property
    def js_done(self) -> int:
        """joint_states samples taken so far."""
        return int(self.loop[sk.LP_JS_J])

    @property
    def est_done(self) -> int:
        """Estimator snapshots taken so far."""
        return -(-self.k_done // self.prep.est_every)

    def advance(self, k_stop: int) -> None:
        """Compute the steps up to (not including) `k_stop` (clipped to the run)."""
        k_stop = min(int(k_stop), self.prep.steps + 1)
        if k_stop <= self.k_done:
            return
        prep, st = self.prep, self.prep.est
        sk.simulate(prep.steps, self.k_done, k_stop, prep.pc, prep.change_steps, prep.cc, prep.lc, prep.tc,
                    prep.dist, prep.dist_sample_s, prep.state, prep.meas, prep.ds, prep.cs, prep.jc, prep.jitter,
                    self.mode, self.scenario.estimator.forgetting_factor, st.paper, st.block, st.eq_v, st.eq_w,
                    st.rc, prep.est_every, self.est_log, self.step_log, self.js_log, self.summary, prep.fa, prep.fac,
                    prep.em, self.loop)
        self.k_done = k_stop
        if self.finished:
            finish_step_log(self.step_log)

    def log(self) -> SimLog:
        """The SimLog of the finished run."""
        if not self.finished:
            raise RuntimeError('Stepper.log: the run is not finished')
        log = build_log(self.scenario, self.prep, self.est_log, self.step_log, self.summary)
        log.joint_states = self.js_log
        return log


def simulate(scenario: Scenario, log_steps: bool = True) -> SimLog:
    """Run one scenario offline; deterministic for a given scenario (seed included)."""
    run = Stepper(scenario, log_steps)
    run.advance(run.steps + 1)
    return run.log()


def finish_step_log(step_log: Array) -> None:
    """The last row has no step after it: it repeats the voltages of the one before (0 in a 0-step run)."""
    n = len(step_log)
    if n:
        step_log[-1, sk.L_VOLT : sk.L_VOLT + 2] = step_log[-2, sk.L_VOLT : sk.L_VOLT + 2] if n > 1 else 0.0


def build_log(scenario: Scenario, prep: Prepared, est_log: Array, step_log: Array, summary: Array) -> SimLog:
    """SimLog from the kernel's raw output."""
    period = scenario.sim.control_period_s
    phys, extra = extract_snapshots(scenario.estimator, scenario.estimator_model(), est_log)
    estimates = estimate_log(scenario.estimator.mode, np.arange(len(est_log)) * prep.est_every * period, phys, extra)
    truth = prep.truth
    n = len(step_log)
    cols = step_log
    return SimLog(
        period_s=period, time_s=np.arange(n) * period,
        joint_pos_rad=cols[:, sk.L_POS : sk.L_POS + 2], joint_vel_rad_s=cols[:, sk.L_VEL : sk.L_VEL + 2],
        joint_effort_nm=cols[:, sk.L_EFF : sk.L_EFF + 2], voltage_v=cols[:, sk.L_VOLT : sk.L_VOLT + 2],
        cmd_vel=cols[:, sk.L_CMD : sk.L_CMD + 2], ref_pose=cols[:, sk.L_REF : sk.L_REF + 3],
        true_state=cols[:, sk.L_TRUE : sk.L_TRUE + 5], odom=cols[:, sk.L_ODOM : sk.L_ODOM + 5],
        estimates=estimates, true_inertia=truth, excitation_gate=cols[:, sk.L_GATE],
        scenario={'summary_raw': summary.tolist(), 'steps': prep.steps, **scenario.to_flat(),
                  'reference_time_stretch': prep.reference_check.stretch,
                  'reference_warning': prep.reference_check.message()},
    )
