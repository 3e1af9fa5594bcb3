"""Streaming estimator: one update per joint_states sample, both modes behind one interface."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from evarobot_lowlevel.estimation import rls
from evarobot_lowlevel.estimation import robust as rb
from evarobot_lowlevel.estimation.extract import Physical, from_paper, from_robust, sanitise
from evarobot_lowlevel.estimation.model import EstimatorModel, paper_theta0, robust_constants
from evarobot_lowlevel.estimation.params import EstimatorParams
from evarobot_lowlevel.estimation.stamps import clock_gains, clock_step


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


class EstimatorState:
    """The kernels' state arrays of one estimator (shared by the streaming class and the simulator)."""

    def __init__(self, params: EstimatorParams, model: EstimatorModel) -> None:
        """Fresh state: nominal robot, no data."""
        self.paper = rls.paper_initial_state(paper_theta0(model), params.initial_covariance)
        self.rc = robust_constants(params, model)
        self.block = np.zeros(rb.BS_SIZE)
        self.block[rb.BS_HOLDOFF] = self.rc[rb.RC_HOLDOFF]
        self.eq_v = np.zeros(rb.ES_SIZE)
        self.eq_w = np.zeros(rb.ES_SIZE)
        self.eq_v[rb.ES_THETA : rb.ES_THETA + 3] = self.rc[rb.RC_EQ_V : rb.RC_EQ_V + 3]
        self.eq_w[rb.ES_THETA : rb.ES_THETA + 3] = self.rc[rb.RC_EQ_W : rb.RC_EQ_W + 3]


def excitation(params: EstimatorParams, state: EstimatorState) -> float:
    """Smallest ratio of data information to prior weight over the robust parameters (>= 1: excited)."""
    if params.mode == 'paper':
        p = state.paper[rls.PS_P : rls.PS_P + 36].reshape(6, 6)
        return float(params.initial_covariance / max(np.trace(p) / 6.0, 1e-300))
    ratios = []
    for eq, base in ((state.eq_v, rb.RC_EQ_V), (state.eq_w, rb.RC_EQ_W)):
        diag = np.abs(eq[rb.ES_SZP : rb.ES_SZP + 9].reshape(3, 3).diagonal())
        lam = state.rc[base + 3 : base + 6]
        ratios.extend(diag / np.maximum(lam, 1e-300))
    return float(min(ratios))


def physical(params: EstimatorParams, model: EstimatorModel, state: EstimatorState) -> Physical:
    """Unsanitised physical parameters of the current state."""
    if params.mode == 'paper':
        ps = state.paper
        p_diag = ps[rls.PS_P : rls.PS_P + 36].reshape(6, 6).diagonal()
        sse = ps[[rls.PS_SSE_V, rls.PS_SSE_W]]
        return from_paper(model, ps[rls.PS_THETA : rls.PS_THETA + 12], p_diag, sse[None, :],
                          np.array([ps[rls.PS_COUNT]]), params.forgetting_factor)
    return from_robust(model, *rb.output(state.block, state.eq_v, state.eq_w, state.rc))


class Estimator:
    """Payload, inertia and CoM estimator fed with joint_states (and the commanded reference)."""

    def __init__(self, params: EstimatorParams, model: EstimatorModel) -> None:
        """Start from the nominal robot."""
        self.params = params
        self.model = model
        self.reset()

    def reset(self) -> None:
        """Forget all data (service `estimator/reset`)."""
        self.state = EstimatorState(self.params, self.model)
        self.samples = 0
        self.rejected = 0
        self._last_good: Physical | None = None
        self._last_ns: int | None = None  # stamp of the last sample used
        self._first_ns = 0
        self._clock = (0.0, self.model.period_s)  # recovered time of the last sample (s from the first), period
        self._gains = clock_gains(self.params.stamp_filter_s, self.model.period_s)
        self._prev = (0.0, 0.0, 0.0, 0.0)  # its velocities and positions (left, right)
        self._volt = [0.0, 0.0, 0]  # sums of the applied voltages since then, and their count
        self._dt_mean = math.nan
        self._jitter_var = 0.0
        self.torque_source = 'effort'

    def add_voltage(self, left_v: float, right_v: float, periods: int = 1) -> None:
        """Applied armature voltage (/wheel_voltage) of one control period, or the sums of `periods` of
        them, for samples without effort."""
        if math.isfinite(left_v) and math.isfinite(right_v) and periods > 0:
            self._volt[0] += left_v
            self._volt[1] += right_v
            self._volt[2] += periods

    @property
    def stamp_jitter_s(self) -> float:
        """Standard deviation of the stamps around the recovered sample times (smoothed; 0 with the tracker off)."""
        return math.sqrt(self._jitter_var)

    @property
    def input_rate_hz(self) -> float:
        """Rate of the samples used, from their stamps (smoothed over about 100 samples)."""
        return 1.0 / self._dt_mean if self._dt_mean > 0.0 else math.nan

    def update(self, vel_left: float | None, vel_right: float | None, effort_left: float | None = None,
               effort_right: float | None = None, v_ref: float = 0.0, w_ref: float = 0.0, *,
               stamp_ns: int | None = None, pos_left: float = math.nan, pos_right: float = math.nan) -> bool:
        """One joint_states sample: wheel speeds (rad/s), wheel torques (N m; None = no effort), reference.

        `stamp_ns` is the sample's stamp: the interval to the previous sample used comes from the times
        recovered from the stamps (estimation.stamps; None: one nominal period, model.period_s). Without
        velocities (None) the speed is the position difference over that interval (the first such
        sample only anchors the positions); without effort the torque comes from the mean /wheel_voltage since
        the previous sample (`add_voltage`) and the motor model. False (sample not used) for non-finite
        input, a stamp not after the previous one, or no torque source.
        """
        have = self._last_ns is not None
        if stamp_ns is None:
            stamp_ns = (self._last_ns + int(round(self.model.period_s * 1e9))) if have else 0
        if have:
            clock = clock_step(*self._clock, (stamp_ns - self._first_ns) * 1e-9, *self._gains,
                               1.0 / self.model.period_s)
            dt = clock[0] - self._clock[0]
        else:
            clock, dt = (0.0, self._clock[1]), 0.0
        if have and not dt > 0.0:
            self.rejected += 1
            return False
        if vel_left is None or vel_right is None:
            if not have:
                self._first_ns = self._last_ns = stamp_ns
                self._clock = clock
                self._prev = (0.0, 0.0, pos_left, pos_right)
                return False
            vel_left = (pos_left - self._prev[2]) / dt
            vel_right = (pos_right - self._prev[3]) / dt
        tau_mean = effort_left is None or effort_right is None
        if tau_mean:
            n = self._volt[2]
            if have and n == 0:
                self.rejected += 1
                return False
            e_l, e_r = (self._volt[0] / n, self._volt[1] / n) if n else (0.0, 0.0)
            effort_left = self.model.torque_from_voltage(e_l, 0.5 * (self._prev[0] + vel_left))
            effort_right = self.model.torque_from_voltage(e_r, 0.5 * (self._prev[1] + vel_right))
        r, sep = self.model.wheel_radius_m, self.model.wheel_separation_m
        v = 0.5 * r * (vel_right + vel_left)  # inverse of eq. (7)
        w = r * (vel_right - vel_left) / sep
        tau_sum, tau_diff = effort_right + effort_left, effort_right - effort_left
        st = self.state
        if self.params.mode == 'paper':
            ok = rls.paper_update(st.paper, dt, v, w, tau_sum, tau_diff, self.params.forgetting_factor,
                                  self.model.period_s, tau_mean)
        else:
            ok = rb.robust_update(st.block, st.eq_v, st.eq_w, st.rc, dt, v, w, tau_sum, tau_diff, v_ref, w_ref,
                                  tau_mean)
        if ok:
            self.samples += 1
            if have:
                self._dt_mean = dt if not self._dt_mean > 0.0 else self._dt_mean + 0.01 * (dt - self._dt_mean)
                dev = (stamp_ns - self._last_ns) * 1e-9 - dt  # stamp interval minus recovered interval
                self._jitter_var += 0.01 * (0.5 * dev * dev - self._jitter_var)
            if not have:
                self._first_ns = stamp_ns
            self._last_ns = stamp_ns
            self._clock = clock
            self._prev = (vel_left, vel_right, pos_left, pos_right)
            self._volt = [0.0, 0.0, 0]
            self.torque_source = 'voltage' if tau_mean else 'effort'
        else:
            self.rejected += 1
        return bool(ok)

    def estimate(self) -> Estimate:
        """Current estimate; never NaN, inf or a negative mass (falls back to the last good one)."""
        phys, replaced = sanitise(physical(self.params, self.model, self.state), self._last_good, self.model)
        self._last_good = phys  # bad groups already hold their last good values
        st = self.state
        warnings = []
        if replaced:
            warnings.append('estimate not physical yet: holding the last good one')
        exc = excitation(self.params, st)
        if exc < 1.0:
            warnings.append('trajectory does not excite every parameter: estimates lean on the prior')
        if self.params.mode == 'paper':
            e_v, e_w, changes = st.paper[rls.PS_E_V], st.paper[rls.PS_E_W], 0
        else:
            e_v, e_w, changes = st.block[rb.BS_E_V], st.block[rb.BS_E_W], int(st.block[rb.BS_CHANGES])
        return Estimate(
            mode=self.params.mode,
            mass_kg=float(phys.mass_kg[0]),
            payload_kg=float(phys.payload_kg[0]),
            d_m=float(phys.d_m[0]),
            inertia_kg_m2=float(phys.inertia_kg_m2[0]),
            inertia_with_d_kg_m2=float(phys.inertia_with_d_kg_m2[0]),
            mass_std_kg=float(phys.mass_std_kg[0]),
            d_std_m=float(phys.d_std_m[0]),
            inertia_std_kg_m2=float(phys.inertia_std_kg_m2[0]),
            e_v=float(e_v),
            e_w=float(e_w),
            excitation=exc,
            changes=changes,
            samples=self.samples,
            rejected=self.rejected,
            warnings=tuple(warnings),
            input_rate_hz=self.input_rate_hz,
            torque_source=self.torque_source,
        )
