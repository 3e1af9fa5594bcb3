"""Batch mode for Monte Carlo studies: many robots (payloads, seeds) in parallel, no per-step logs."""

from __future__ import annotations

import dataclasses

import numpy as np

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.sim import kernel as sk
from evarobot_lowlevel.sim.log import EstimateLog, TrueInertia
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import estimate_log, extract_snapshots, mode_code, prepare


@dataclasses.dataclass
class BatchResult:
    """Per robot: its scenario, estimate log, truth segments, tracking RMS and max (m), saturated share; the
    excitation's time with its gate over 0.5 and the gate's integral (s), the tracking RMS over that time (m,
    NaN when never)."""

    scenarios: list[Scenario]
    estimates: list[EstimateLog]
    true_inertia: list[list[TrueInertia]]
    tracking_rms_m: np.ndarray
    tracking_max_m: np.ndarray
    saturated_share: np.ndarray
    excitation_active_s: np.ndarray
    excitation_gate_integral_s: np.ndarray
    tracking_rms_excited_m: np.ndarray
    reference_time_stretch: float = 1.0


_SHARED_ARRAYS = (
    ('controller constants (PI gains, wheel radii, separation, motor model)', lambda p: p.cc),
    ('velocity and voltage limits', lambda p: p.lc),
    ('joint_states sensor constants', lambda p: p.jc),
    ('feedforward constants', lambda p: p.fac),
    ('estimator model (wheel radii, separation, motor model)', lambda p: p.em),
    ('estimator constants', lambda p: p.est.rc),
)


def simulate_batch(scenarios: list[Scenario], log_rate_hz: float = 10.0) -> BatchResult:
    """Run robots that share timing, controller, limits, reference and estimator settings.

    Estimates are logged at `log_rate_hz` (a full estimator snapshot per row: at 50 Hz, 64 robots x
    60 s is 270 MB, and writing it costs more than simulating).
    """
    first = scenarios[0]
    shared = ('sim', 'controller', 'limits', 'trajectory', 'estimator', 'joint_states')
    for sc in scenarios[1:]:
        for name in shared:
            if getattr(sc, name) != getattr(first, name):
                raise ParameterError(f'batch: every scenario must share the {name} parameters')
        if sc.disturbance.sample_time_s != first.disturbance.sample_time_s:
            raise ParameterError('batch: every scenario must share disturbance.sample_time_s')
    preps = [prepare(sc) for sc in scenarios]
    p0 = preps[0]
    if any(not np.array_equal(p.tc, p0.tc) for p in preps[1:]):
        raise ParameterError('batch: every robot must get the same reference (time scaling differs with the '
                             'payload: set trajectory.time_scaling off or run one batch per payload)')
    # The kernel takes one copy of the controller's, limits', sensors', feedforward's and estimator's
    # constants (they hold the wheel radii, separation and motor values the model gives): every robot must
    # have the same, or it would silently run with the first robot's.
    for label, get in _SHARED_ARRAYS:
        if any(not np.array_equal(get(p), get(p0), equal_nan=True) for p in preps[1:]):
            raise ParameterError(f'batch: every robot must share the {label} (run one batch per model)')
    mode = mode_code(first.estimator)
    n = len(scenarios)
    stack = lambda name: np.ascontiguousarray(np.stack([getattr(p, name) for p in preps]))  # noqa: E731
    dist = np.stack([p.dist for p in preps])
    ps = np.stack([p.est.paper for p in preps])
    bs = np.stack([p.est.block for p in preps])
    esv = np.stack([p.est.eq_v for p in preps])
    esw = np.stack([p.est.eq_w for p in preps])
    period = first.sim.control_period_s
    est_every = max(1, int(round(1.0 / (log_rate_hz * period))))
    n_est = p0.steps // est_every + 1
    est_log = np.zeros((n, n_est, sk.estimator_width(mode)))
    summary = np.zeros((n, sk.S_SIZE))
    # A plant that is not the model carries two more states (winding temperatures): pad the others.
    width = max(len(p.state) for p in preps)
    state = np.ascontiguousarray(np.stack([np.concatenate([p.state, np.zeros(width - len(p.state))]) for p in preps]))
    meas, cs, fa = stack('meas'), stack('cs'), stack('fa')
    ds, jitter = stack('ds'), stack('jitter')
    # Payload schedules padded to one length: the last segment repeated, from a step never reached.
    n_seg = max(len(p.pc) for p in preps)
    pc = np.stack([np.vstack([p.pc] + [p.pc[-1:]] * (n_seg - len(p.pc))) for p in preps])
    change_steps = np.stack([np.concatenate([p.change_steps, np.full(n_seg - len(p.pc), p0.steps + 1)])
                             for p in preps]).astype(np.int64).reshape(n, n_seg - 1)
    sk.simulate_batch(p0.steps, pc, change_steps, p0.cc, p0.lc, p0.tc, dist, p0.dist_sample_s, state, meas, ds, cs,
                      p0.jc, jitter, mode, first.estimator.forgetting_factor, ps, bs, esv, esw, p0.est.rc, est_every,
                      est_log, summary, fa, p0.fac, p0.em)
    times = np.arange(n_est) * est_every * period
    model = first.estimator_model()
    estimates = []
    for i in range(n):
        phys, extra = extract_snapshots(first.estimator, model, est_log[i])
        estimates.append(estimate_log(first.estimator.mode, times, phys, extra))
    samples = p0.steps + 1
    active = summary[:, sk.S_EXC_STEPS]
    with np.errstate(invalid='ignore', divide='ignore'):
        rms_excited = np.where(active > 0, np.sqrt(summary[:, sk.S_EXC_SUMSQ] / np.maximum(active, 1.0)), np.nan)
    return BatchResult(
        scenarios=scenarios, estimates=estimates, true_inertia=[p.truth for p in preps],
        tracking_rms_m=np.sqrt(summary[:, sk.S_SUMSQ] / samples), tracking_max_m=summary[:, sk.S_MAXERR],
        saturated_share=summary[:, sk.S_SAT] / max(p0.steps, 1),
        excitation_active_s=active * period, excitation_gate_integral_s=summary[:, sk.S_GATE_SUM] * period,
        tracking_rms_excited_m=rms_excited,
        reference_time_stretch=p0.reference_check.stretch,
    )
