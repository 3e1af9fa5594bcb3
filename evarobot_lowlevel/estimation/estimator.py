"""Streaming estimator: one update per joint_states sample, both modes behind one interface."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from evarobot_lowlevel.estimation import stream as st
from evarobot_lowlevel.estimation.extract import Physical, from_paper, from_robust, is_physical, sanitise
from evarobot_lowlevel.estimation.model import EstimatorModel, paper_theta0, robust_constants
from evarobot_lowlevel.estimation.paper import (PS_COUNT, PS_E_V, PS_E_W, PS_P, PS_SIZE, PS_SSE_V, PS_SSE_W, PS_THETA,
                                                paper_initial_state)
from evarobot_lowlevel.estimation.params import EstimatorParams
from evarobot_lowlevel.estimation.robust.estimator import output
from evarobot_lowlevel.estimation.robust.layout import (BS_CHANGES, BS_E_V, BS_E_W, BS_HOLDOFF, BS_SIZE, BS_USE,
                                                        EQ_LAMBDA, ES_SIZE, ES_SNAP, ES_SZP, RC_EQ_V, RC_EQ_W,
                                                        RC_HOLDOFF)
from evarobot_lowlevel.estimation.robust.sums import initial_prior
from evarobot_lowlevel.estimation.stamps import clock_gains


@dataclasses.dataclass(frozen=True)
class Estimate:
    """One estimate with its uncertainty and health, as the node and the bags publish it."""

    mode: str
    mass_kg: float
    payload_kg: float
    d_m: float
    inertia_kg_m2: float
    inertia_with_d_kg_m2: float
    mass_std_kg: float
    d_std_m: float
    inertia_std_kg_m2: float
    e_v: float
    e_w: float
    excitation: float
    changes: int
    samples: int
    rejected: int
    warnings: tuple[str, ...]
    input_rate_hz: float = math.nan  # from the stamps of the samples used
    torque_source: str = 'effort'  # effort (measured current) or voltage (wheel_voltage + motor model)
    candidate: bool = False  # a change candidate is the output (robust), not yet committed
    mass_drift_share: float = 0.0  # drift check's share pi in the mass and d interval (robust; 0: its own)
    inertia_drift_share: float = 0.0  # the same for the inertia interval
    physical: bool = True  # False: the raw estimate was not physical, the values are the last good ones held


class EstimatorState:
    """The kernels' state arrays of one estimator (shared by the streaming class and the simulator)."""

    def __init__(self, params: EstimatorParams, model: EstimatorModel) -> None:
        """Fresh state: nominal robot, no data."""
        self.paper = paper_initial_state(paper_theta0(model), params.initial_covariance)
        self.rc = robust_constants(params, model)
        self.block = np.zeros(BS_SIZE)
        self.block[BS_HOLDOFF] = self.rc[RC_HOLDOFF]
        self.eq_v = np.zeros(ES_SIZE)
        self.eq_w = np.zeros(ES_SIZE)
        initial_prior(self.eq_v, self.rc, RC_EQ_V)
        initial_prior(self.eq_w, self.rc, RC_EQ_W)


def snapshot_width(params: EstimatorParams) -> int:
    """Columns of one estimator-state snapshot (`snapshot`, `estimates`)."""
    return PS_SIZE if params.mode == 'paper' else BS_SIZE + 2 * ES_SNAP


def snapshot(params: EstimatorParams, state: EstimatorState, out: np.ndarray) -> None:
    """Copy the kernels' state into one snapshot row (paper: PS_*; robust: block, eq_v, eq_w up to ES_SNAP)."""
    if params.mode == 'paper':
        out[: PS_SIZE] = state.paper
    else:
        b, e = BS_SIZE, ES_SNAP
        out[:b], out[b : b + e], out[b + e : b + 2 * e] = state.block, state.eq_v[:e], state.eq_w[:e]


def excitation(params: EstimatorParams, rc: np.ndarray, snaps: np.ndarray) -> np.ndarray:
    """Per snapshot row: the smallest ratio of data information to prior weight over the robust
    parameters (>= 1: excited); paper mode (rc unused): the initial covariance over the mean variance."""
    if params.mode == 'paper':
        p = snaps[:, PS_P : PS_P + 36].reshape(-1, 6, 6)
        return params.initial_covariance / np.maximum(np.trace(p, axis1=1, axis2=2) / 6.0, 1e-300)
    b, e = BS_SIZE, ES_SNAP
    ratios = []
    for eq, base in ((snaps[:, b : b + e], RC_EQ_V), (snaps[:, b + e : b + 2 * e], RC_EQ_W)):
        diag = np.abs(eq[:, ES_SZP : ES_SZP + 9][:, [0, 4, 8]])
        ratios.append(diag / np.maximum(rc[base + EQ_LAMBDA : base + EQ_LAMBDA + 3], 1e-300))
    ratio = np.hstack(ratios)
    smallest = ratio[:, 0]
    for j in range(1, ratio.shape[1]):  # as Python's min over the six: a NaN is kept only where it comes first
        smallest = np.where(ratio[:, j] < smallest, ratio[:, j], smallest)
    return smallest


def physical(params: EstimatorParams, model: EstimatorModel, rc: np.ndarray, snaps: np.ndarray,
             share: np.ndarray | None = None) -> Physical:
    """Unsanitised physical parameters of snapshot rows; `share` (n, 2), if given, receives the drift
    check's shares of the v- and w-equation (`robust.estimator.output`; 0 in paper mode)."""
    if params.mode == 'paper':
        if share is not None:
            share[:] = 0.0
        p_diag = np.diagonal(snaps[:, PS_P : PS_P + 36].reshape(-1, 6, 6), axis1=1, axis2=2)
        sse = snaps[:, [PS_SSE_V, PS_SSE_W]]
        return from_paper(model, snaps[:, PS_THETA : PS_THETA + 12], p_diag, sse,
                          np.ascontiguousarray(snaps[:, PS_COUNT]), params.forgetting_factor)
    return from_robust(model, *output(snaps, rc, share))


def candidate_rows(params: EstimatorParams, snaps: np.ndarray) -> np.ndarray:
    """Per snapshot row: 1.0 where a change candidate is the output (robust BS_USE), else 0.0."""
    if params.mode == 'paper':
        return np.zeros(len(snaps))
    return (snaps[:, BS_USE] > 0.0).astype(np.float64)


def estimates(params: EstimatorParams, model: EstimatorModel, rc: np.ndarray, snaps: np.ndarray,
              stream_rows: np.ndarray, last_good: Physical | None) -> tuple[list[Estimate], Physical]:
    """The Estimate of each snapshot row (`snapshot`) with its streaming-state row (`stream.SS_*`).

    `last_good`: the sanitised estimate before these rows (None: none yet). Returns the estimates and
    the last row's sanitised parameters (the next call's `last_good`): rows taken one at a time give
    what all at once give.
    """
    share = np.zeros((len(snaps), 2))
    raw = physical(params, model, rc, snaps, share)
    candidate = candidate_rows(params, snaps).tolist()
    share_v, share_w = share[:, 0].tolist(), share[:, 1].tolist()
    replaced = ~is_physical(raw)
    phys, _ = sanitise(raw, last_good, model)
    exc = excitation(params, rc, snaps).tolist()
    if params.mode == 'paper':
        e_v, e_w, changes = snaps[:, PS_E_V].tolist(), snaps[:, PS_E_W].tolist(), [0] * len(snaps)
    else:
        e_v, e_w = snaps[:, BS_E_V].tolist(), snaps[:, BS_E_W].tolist()
        changes = [int(c) for c in snaps[:, BS_CHANGES].tolist()]
    cols = {f.name: getattr(phys, f.name).tolist() for f in dataclasses.fields(Physical)}
    out = []
    for i, (ss, bad) in enumerate(zip(stream_rows.tolist(), replaced.tolist())):
        warnings = []
        if bad:
            warnings.append('estimate not physical yet: holding the last good one')
        if exc[i] < 1.0:
            warnings.append('trajectory does not excite every parameter: estimates lean on the prior')
        dt_mean = ss[st.SS_DT_MEAN]
        out.append(Estimate(params.mode, **{name: col[i] for name, col in cols.items()}, e_v=e_v[i], e_w=e_w[i], excitation=exc[i],
                            changes=changes[i], samples=int(ss[st.SS_SAMPLES]), rejected=int(ss[st.SS_REJECTED]),
                            warnings=tuple(warnings), input_rate_hz=1.0 / dt_mean if dt_mean > 0.0 else math.nan,
                            torque_source='voltage' if ss[st.SS_VOLTAGE] else 'effort',
                            candidate=candidate[i] > 0.0, mass_drift_share=share_v[i], inertia_drift_share=share_w[i],
                            physical=not bad))
    last = Physical(**{f.name: getattr(phys, f.name)[-1:] for f in dataclasses.fields(Physical)})
    return out, last


class Estimator:
    """Payload, inertia and CoM estimator fed with joint_states (and the commanded reference)."""

    def __init__(self, params: EstimatorParams, model: EstimatorModel) -> None:
        """Start from the nominal robot."""
        self.params = params
        self.model = model
        self.constants = np.zeros(st.SK_SIZE)
        k = self.constants
        k[st.SK_ROBUST] = 0.0 if params.mode == 'paper' else 1.0
        k[st.SK_GAMMA], k[st.SK_PERIOD], k[st.SK_INV_PERIOD] = (params.forgetting_factor, model.period_s,
                                                                1.0 / model.period_s)
        k[st.SK_ALPHA], k[st.SK_BETA] = clock_gains(params.stamp_filter_s, model.period_s)
        k[st.SK_R], k[st.SK_SEP] = model.wheel_radius_m, model.wheel_separation_m
        k[st.SK_K_L], k[st.SK_K_R] = model.left_wheel_radius_multiplier, model.right_wheel_radius_multiplier
        k[st.SK_TORQUE_PER_A], k[st.SK_EMF], k[st.SK_RESISTANCE] = (model.torque_per_a, model.emf_per_rad_s,
                                                                    model.resistance_ohm)
        self.reset()

    def reset(self) -> None:
        """Forget all data (service `estimator/reset`)."""
        self.state = EstimatorState(self.params, self.model)
        self.stream = np.zeros(st.SS_SIZE)  # layout stream.SS_*
        self.stream[st.SS_PERIOD] = self.model.period_s
        self.stamps = np.zeros(st.NS_SIZE, np.int64)  # layout stream.NS_*
        self.stamps[st.NS_PERIOD] = int(round(self.model.period_s * 1e9))
        self._last_good: Physical | None = None
        self._row = np.zeros((1, snapshot_width(self.params)))

    @property
    def samples(self) -> int:
        """Samples used since the last reset."""
        return int(self.stream[st.SS_SAMPLES])

    @property
    def rejected(self) -> int:
        """Samples not used since the last reset."""
        return int(self.stream[st.SS_REJECTED])

    @property
    def torque_source(self) -> str:
        """Where the last sample used took its torque from: effort (measured current) or voltage."""
        return 'voltage' if self.stream[st.SS_VOLTAGE] else 'effort'

    def add_voltage(self, left_v: float, right_v: float, periods: int = 1) -> None:
        """Applied armature voltage (/wheel_voltage) of one control period, or the sums of `periods` of
        them, for samples without effort."""
        st.add_voltage(self.stream, left_v, right_v, periods)

    @property
    def stamp_jitter_s(self) -> float:
        """Standard deviation of the stamps around the recovered sample times (smoothed; 0 with the tracker off)."""
        return math.sqrt(self.stream[st.SS_JITTER_VAR])

    @property
    def input_rate_hz(self) -> float:
        """Rate of the samples used, from their stamps (smoothed over about 100 samples)."""
        dt_mean = self.stream[st.SS_DT_MEAN]
        return 1.0 / dt_mean if dt_mean > 0.0 else math.nan

    def update(self, vel_left: float | None, vel_right: float | None, effort_left: float | None = None,
               effort_right: float | None = None, v_ref: float = 0.0, w_ref: float = 0.0, *,
               stamp_ns: int | None = None, pos_left: float = math.nan, pos_right: float = math.nan) -> bool:
        """One joint_states sample: wheel speeds (rad/s), wheel torques (N m; None = no effort), reference.

        `stamp_ns` is the sample's stamp: the interval to the previous sample used comes from the times
        recovered from the stamps (estimation.stamps; None: one nominal period, model.period_s). Without
        velocities (None) the speed is the position difference over that interval (the first such
        sample only anchors the positions); without effort the torque comes from the mean /wheel_voltage since
        the previous sample (`add_voltage`) and the motor model. False (sample not used) for non-finite
        input, a stamp not after the previous one, or no torque source. The steps: estimation.stream.
        """
        has_vel = vel_left is not None and vel_right is not None
        has_effort = effort_left is not None and effort_right is not None
        st_ = self.state
        return bool(st.update_one(
            self.stream, self.stamps, self.constants, st_.paper, st_.block, st_.eq_v, st_.eq_w, st_.rc, has_vel,
            float(vel_left) if has_vel else 0.0, float(vel_right) if has_vel else 0.0, has_effort,  # type: ignore[arg-type]
            float(effort_left) if has_effort else 0.0, float(effort_right) if has_effort else 0.0,  # type: ignore[arg-type]
            float(v_ref), float(w_ref), stamp_ns is not None, int(stamp_ns) if stamp_ns is not None else 0,
            float(pos_left), float(pos_right)))

    def estimate(self) -> Estimate:
        """Current estimate; never NaN, inf or a negative mass (falls back to the last good one)."""
        snapshot(self.params, self.state, self._row[0])
        (est,), self._last_good = estimates(self.params, self.model, self.state.rc, self._row, self.stream[None, :],
                                            self._last_good)
        return est
