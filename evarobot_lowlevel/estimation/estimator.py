"""Streaming estimator: one update per joint_states sample, both modes behind one interface."""

from __future__ import annotations

import dataclasses

import numpy as np

from evarobot_lowlevel.estimation import rls
from evarobot_lowlevel.estimation import robust as rb
from evarobot_lowlevel.estimation.extract import Physical, from_paper, from_robust, sanitise
from evarobot_lowlevel.estimation.model import EstimatorModel, paper_theta0, robust_constants
from evarobot_lowlevel.estimation.params import EstimatorParams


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

    def update(self, vel_left: float, vel_right: float, effort_left: float, effort_right: float,
               v_ref: float = 0.0, w_ref: float = 0.0) -> bool:
        """One sample: wheel speeds (rad/s), wheel torques (N m), reference; False if rejected."""
        r, sep = self.model.wheel_radius_m, self.model.wheel_separation_m
        v = 0.5 * r * (vel_right + vel_left)  # inverse of eq. (7)
        w = r * (vel_right - vel_left) / sep
        tau_sum, tau_diff = effort_right + effort_left, effort_right - effort_left
        st = self.state
        if self.params.mode == 'paper':
            ok = rls.paper_update(st.paper, v, w, tau_sum, tau_diff, self.params.forgetting_factor)
        else:
            ok = rb.robust_update(st.block, st.eq_v, st.eq_w, st.rc, v, w, tau_sum, tau_diff, v_ref, w_ref)
        if ok:
            self.samples += 1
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
        )
