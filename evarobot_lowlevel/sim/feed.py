"""The estimator's output as the live controller receives it, computed inside the simulator's loop.

Offline, adaptive feedforward gets what controller_node gets on the live graph: payload, J_t and d
(estimator/inertia) at the estimator's publish rate, and the standard deviations, excitation and change
count (/diagnostics) once a second. Same formulas as estimation/extract.py (`from_paper`,
`from_robust`), on one state row, without the vectorised NumPy; the robust output through
`robust.estimator.output_row`, as the node has it.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel._jit import cold_kernel, inline_kernel, kernel
from evarobot_lowlevel.control import feedforward as ff
from evarobot_lowlevel.control.kernels import CS_MEFF
from evarobot_lowlevel.estimation.extract import md_of_both
from evarobot_lowlevel.estimation.model import EstimatorModel
from evarobot_lowlevel.estimation.paper import PS_COUNT, PS_P, PS_SSE_V, PS_SSE_W, PS_THETA
from evarobot_lowlevel.estimation.params import EstimatorParams
from evarobot_lowlevel.estimation.robust.drift import DRIFT_ROW_WORK, recent_estimate
from evarobot_lowlevel.estimation.robust.estimator import OUTPUT_WORK, output_row
from evarobot_lowlevel.estimation.robust.layout import (BS_CAND, BS_CHANGES, BS_USE, ES_SZP, RC_DRIFT_GAMMA, RC_EQ_V,
                                                        RC_EQ_W)
from evarobot_lowlevel.state_layouts import Layout
from evarobot_lowlevel.trajectory.excitation import (XC_CAND_BLOCKS, XC_DECAY, XC_GATE_FLOOR, XC_MODE, XC_RECENT_STD,
                                                     XC_TARGET_STD)

# Model vector: the estimator's model, then the feed's rates.
MODEL = Layout('EM_', (
    ('EM_R', 1, 'wheel radius (m)'),
    ('EM_SEP', 1, 'wheel separation (m)'),
    ('EM_EXTRA_M', 1, 'reflected rotor mass (kg)'),
    ('EM_EXTRA_J', 1, 'reflected rotor inertia (kg m^2)'),
    ('EM_ROBOT_M', 1, 'bare robot mass (kg)'),
    ('EM_H', 1, 'control period (s)'),
    ('EM_GAMMA', 1, 'paper mode: forgetting factor gamma'),
    ('EM_RHO0', 1, 'paper mode: initial covariance rho_0'),
    ('EM_ON', 1, 'adaptive feed on (1) or off (0)'),
    ('EM_EVERY', 1, 'steps between estimates (the publish rate)'),
    ('EM_DIAG_EVERY', 1, 'steps between diagnostics (1 Hz)'),
))
# Output of `estimate_physical`.
OUTPUT = Layout('EO_', (
    ('EO_PAYLOAD', 1, 'payload (kg)'),
    ('EO_INERTIA', 1, 'J_t (kg m^2)'),
    ('EO_D', 1, 'd (m)'),
    ('EO_STD', 3, 'standard deviations of payload, J_t and d'),
    ('EO_EXC', 1, 'excitation'),
    ('EO_CHANGES', 1, 'changes detected'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
EM_R = 0  # 1 slot: wheel radius (m)
EM_SEP = 1  # 1 slot: wheel separation (m)
EM_EXTRA_M = 2  # 1 slot: reflected rotor mass (kg)
EM_EXTRA_J = 3  # 1 slot: reflected rotor inertia (kg m^2)
EM_ROBOT_M = 4  # 1 slot: bare robot mass (kg)
EM_H = 5  # 1 slot: control period (s)
EM_GAMMA = 6  # 1 slot: paper mode: forgetting factor gamma
EM_RHO0 = 7  # 1 slot: paper mode: initial covariance rho_0
EM_ON = 8  # 1 slot: adaptive feed on (1) or off (0)
EM_EVERY = 9  # 1 slot: steps between estimates (the publish rate)
EM_DIAG_EVERY = 10  # 1 slot: steps between diagnostics (1 Hz)
EM_SIZE = 11
EO_PAYLOAD = 0  # 1 slot: payload (kg)
EO_INERTIA = 1  # 1 slot: J_t (kg m^2)
EO_D = 2  # 1 slot: d (m)
EO_STD = 3  # 3 slots: standard deviations of payload, J_t and d
EO_EXC = 6  # 1 slot: excitation
EO_CHANGES = 7  # 1 slot: changes detected
EO_SIZE = 8
# --- end of generated ---


def estimate_model(params: EstimatorParams, model: EstimatorModel, adaptive: bool,
                   diagnostics_rate_hz: float = 1.0) -> NDArray[np.float64]:
    """Model vector of `estimate_physical` and `feed_adaptive` (rates as estimator_node publishes)."""
    em = np.zeros(EM_SIZE)
    em[EM_ON] = 1.0 if adaptive else 0.0
    em[EM_EVERY] = max(1, int(round(1.0 / (params.publish_rate_hz * model.period_s))))
    em[EM_DIAG_EVERY] = max(1, int(round(1.0 / (diagnostics_rate_hz * model.period_s))))
    em[EM_R], em[EM_SEP] = model.wheel_radius_m, model.wheel_separation_m
    em[EM_EXTRA_M], em[EM_EXTRA_J] = model.extra_mass_kg, model.extra_inertia_kg_m2
    em[EM_ROBOT_M], em[EM_H] = model.robot_mass_kg, model.period_s
    em[EM_GAMMA], em[EM_RHO0] = params.forgetting_factor, params.initial_covariance
    return em


@kernel
def estimate_physical(paper: bool, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray,
                      rc: np.ndarray, em: np.ndarray, with_std: bool, out: np.ndarray) -> bool:
    """Fill `out` (EO_* layout; stds etc. only when with_std); False when the estimate is not physical."""
    r, sep, h = em[EM_R], em[EM_SEP], em[EM_H]
    theta_v, cov_v, theta_w, cov_w = np.empty(3), np.empty(9), np.empty(3), np.empty(9)
    if paper:
        c_m, c_d = ps[PS_THETA + 4] / h, ps[PS_THETA + 2] / h
        c_t = ps[PS_THETA + 11] / h
    else:  # what estimator_node publishes: the candidate while it is the output, the drift check's widening
        use = bs[BS_USE] > 0.0
        work = np.empty(OUTPUT_WORK)
        output_row(use, esv, rc, RC_EQ_V, theta_v, cov_v, work)
        output_row(use, esw, rc, RC_EQ_W, theta_w, cov_w, work)
        c_m, c_d, c_t = theta_v[2], theta_v[1], theta_w[2]
    if not (c_m > 0.0 and c_t > 0.0):
        return False
    m_eff = 1.0 / (r * c_m)
    mass = m_eff - em[EM_EXTRA_M]
    inertia = sep / (2.0 * r * c_t) - em[EM_EXTRA_J]
    if not (mass > 1e-12 and inertia > 1e-12 and math.isfinite(mass) and math.isfinite(inertia)):
        return False
    var_md = math.nan
    if not paper:  # d from m d of both equations (extract.md_of_both)
        var_m, var_cd = cov_v[8], cov_v[4]
        var_t, var_cj = cov_w[8], cov_w[4]
        md, var_md = md_of_both(c_m, c_d, c_t, theta_w[1], var_cd, var_cj, r, sep)
        c_d = md * r * c_m
    d = c_d * m_eff / mass
    if not math.isfinite(d):
        return False
    out[EO_PAYLOAD] = max(mass - em[EM_ROBOT_M], 0.0)
    out[EO_INERTIA] = inertia
    out[EO_D] = d
    if not with_std:
        return True
    if paper:
        gamma = em[EM_GAMMA]
        count = max(ps[PS_COUNT], 1.0)
        weight = (1.0 - gamma**count) / (1.0 - gamma) if gamma < 1.0 else count
        s2_v, s2_w = ps[PS_SSE_V] / weight, ps[PS_SSE_W] / weight
        p = ps[PS_P : PS_P + 36]
        var_m, var_d, var_t = s2_v * p[14] / h**2, s2_v * p[7] / h**2, s2_w * p[35] / h**2
        trace = 0.0
        for i in range(6):
            trace += p[7 * i]
        out[EO_EXC] = em[EM_RHO0] / max(trace / 6.0, 1e-300)
        out[EO_CHANGES] = 0.0
    else:
        var_d = var_md * (r * c_m) ** 2
        exc = math.inf
        for eq, base in ((esv, RC_EQ_V), (esw, RC_EQ_W)):
            for i in range(3):
                exc = min(exc, abs(eq[ES_SZP + 4 * i]) / max(rc[base + 3 + i], 1e-300))
        out[EO_EXC] = exc
        out[EO_CHANGES] = bs[BS_CHANGES]
    out[EO_STD] = math.sqrt(max(var_m, 0.0)) / (r * c_m * c_m)
    out[EO_STD + 1] = math.sqrt(max(var_t, 0.0)) * sep / (2.0 * r * c_t * c_t)
    out[EO_STD + 2] = math.sqrt(max(var_d, 0.0)) * m_eff / mass
    for i in range(3):
        if not math.isfinite(out[EO_STD + i]):
            out[EO_STD + i] = 1e6
    return True


@kernel
def feed_adaptive(k: int, paper: bool, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray,
                  rc: np.ndarray, em: np.ndarray, fa: np.ndarray, fac: np.ndarray, cs: np.ndarray,
                  out: np.ndarray) -> None:
    """At step k (a multiple of EM_EVERY: the caller tests it), hand the controller what estimator_node publishes."""
    every = int(em[EM_EVERY])
    diag = k % int(em[EM_DIAG_EVERY]) == 0
    ok = estimate_physical(paper, ps, bs, esv, esw, rc, em, diag, out)
    dt = every * em[EM_H] if k > 0 else 0.0
    if ok:
        ff.adapt_values(fa, fac, cs, CS_MEFF, out[EO_PAYLOAD], out[EO_INERTIA], out[EO_D], dt)
        if diag:
            ff.adapt_health(fa, fac, out[EO_STD], out[EO_STD + 1], out[EO_STD + 2], out[EO_EXC], out[EO_CHANGES],
                            paper)
    else:
        ff.adapt_values(fa, fac, cs, CS_MEFF, math.nan, math.nan, math.nan, dt)


@kernel
def recent_payload_std(bs: np.ndarray, esv: np.ndarray, rc: np.ndarray, em: np.ndarray) -> tuple[float, float]:
    """Robust mode: the payload std (kg) of the estimate's own interval and of the last drift_memory_s alone.

    Own: the estimate's covariance without the drift check's widening (the old estimate's, also while a
    candidate is open). Recent: the drift check's re-estimate from the recent sums
    (`drift.recent_estimate`), the information a change would be resolved with; inf where it cannot be
    solved.
    """
    r = em[EM_R]
    theta, cov = np.empty(3), np.empty(9)
    work = np.empty(OUTPUT_WORK)
    own_rc = rc.copy()
    own_rc[RC_DRIFT_GAMMA] = 0.0  # the drift check off: the interval as the estimate's data make it
    output_row(False, esv, own_rc, RC_EQ_V, theta, cov, work)
    c_m = theta[2]
    if not (c_m > 0.0 and math.isfinite(cov[8])):
        return math.inf, math.inf
    own = math.sqrt(max(cov[8], 0.0)) / (r * c_m * c_m)
    recent, p_recent = np.empty(3), np.empty(9)
    if rc[RC_DRIFT_GAMMA] <= 0.0 or recent_estimate(esv, rc, RC_EQ_V, theta, cov, work[:DRIFT_ROW_WORK], recent,
                                                    p_recent) < 0.0:
        return own, math.inf
    return own, math.sqrt(max(p_recent[8], 0.0)) / (r * c_m * c_m)


# What `excitation_wanted` returns: the wish and the rule it came from (the recent window's keeps its hysteresis).
WISH_OFF = 0.0
WISH_ON = 1.0  # wanted: no physical estimate, the own std, or a young candidate
WISH_RECENT = 2.0  # wanted by the recent window's std


@cold_kernel  # at the diagnostics rate only: not inlined into the 1 kHz loop
def excitation_wanted(paper: bool, ps: np.ndarray, bs: np.ndarray, esv: np.ndarray, esw: np.ndarray,
                      rc: np.ndarray, em: np.ndarray, xc: np.ndarray, was: float, work: np.ndarray) -> float:
    """auto: whether the estimate wants the excitation (WISH_*, > 0: wanted); `was`: the one before; `work`:
    EO_SIZE scratch.

    Wanted with no physical estimate, a payload std of 0 (no data yet: paper mode's at the start) or
    over XC_TARGET_STD, or a change candidate open (robust mode: in its first XC_CAND_BLOCKS blocks, a
    true change's is accepted within a few seconds). In robust mode the std is the estimate's own
    (`recent_payload_std`: a drift check's brief widening is no lack of information), and with
    XC_RECENT_STD set it is also wanted while the last drift_memory_s alone give a payload std over
    XC_RECENT_STD, or over XC_RECENT_STD + 1 while that rule wanted it before (WISH_RECENT): the data a
    change would be resolved with are lacking (a high disturbance), not the estimate. The hysteresis is
    that rule's alone: a wish of a young candidate or of the own std ends with its cause.
    """
    ok = estimate_physical(paper, ps, bs, esv, esw, rc, em, True, work)
    if paper:
        return WISH_ON if not ok or not 0.0 < work[EO_STD] <= xc[XC_TARGET_STD] else WISH_OFF
    if not ok or not work[EO_STD] > 0.0:
        return WISH_ON
    own, recent = recent_payload_std(bs, esv, rc, em)
    on, off = xc[XC_RECENT_STD], xc[XC_RECENT_STD + 1]
    if on > 0.0 and (recent > on or (was == WISH_RECENT and recent > off)):
        return WISH_RECENT
    cand_blocks = xc[XC_CAND_BLOCKS]
    young_candidate = bs[BS_CAND] > 0.0 and (cand_blocks <= 0.0 or bs[BS_CAND] <= cand_blocks)
    return WISH_ON if young_candidate or not own <= xc[XC_TARGET_STD] else WISH_OFF


@kernel
def excitation_gate(k: int, gate: float, want: float, xc: np.ndarray, paper: bool, ps: np.ndarray, bs: np.ndarray,
                    esv: np.ndarray, esw: np.ndarray, rc: np.ndarray, em: np.ndarray,
                    work: np.ndarray) -> tuple[float, float]:
    """The excitation's gate at step k and the estimate's wish (WISH_*, > 0: wanted; trajectory/excitation.py).

    always: 1. auto: the wish (`excitation_wanted`) is renewed at the diagnostics rate, what the live
    controller learns from /diagnostics; the gate is 1 while wished, else it fades by XC_DECAY a step
    and is 0 below XC_GATE_FLOOR.
    """
    if xc[XC_MODE] == 1.0:
        return 1.0, WISH_ON
    if k % int(em[EM_DIAG_EVERY]) == 0:
        want = excitation_wanted(paper, ps, bs, esv, esw, rc, em, xc, want, work)
    if want > 0.0:
        return 1.0, want
    if gate <= 0.0:
        return 0.0, WISH_OFF
    gate *= xc[XC_DECAY]
    return (gate if gate >= XC_GATE_FLOOR else 0.0), WISH_OFF
