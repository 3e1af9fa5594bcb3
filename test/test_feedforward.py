"""Model feedforward and adaptive control: none is today's PI bit for bit, the kernel is eq. (24) with
eq. (1)-(3), adaptive beats the PI alone and falls back to the nominal robot on poor estimates."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from evarobot_lowlevel import _jit
from evarobot_lowlevel.control import feedforward as ff
from evarobot_lowlevel.control.kernels import CS_FF_L, CS_FF_R, CS_MEFF, CS_SIZE
from evarobot_lowlevel.control.controller import ControllerParams, WheelController, adaptive_constants
from evarobot_lowlevel.control.params import LimitParams, PIParams
from evarobot_lowlevel.model.dynamics import BodyConstants, derivatives, steady_state_voltages
from evarobot_lowlevel.model.kernels import MEAS_VEL_L, MEAS_VEL_R
from evarobot_lowlevel.model.params import DisturbanceParams, MotorParams, PayloadParams, RobotParams
from evarobot_lowlevel.model.plant import Plant, PlantParams, initial_state
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import summarise

# Recorded with the code before feedforward existed (commit 3dced59, numba): sha1 of true state,
# applied voltages and wheel speeds, and the tracking RMS (repr). The estimates are left out: the robust
# estimator's change test was rebuilt deliberately since. If a deliberate change of the plant or the
# sensors moves them, record them again with controller.feedforward none.
BEFORE = {
    'default': ({}, 'f5cbaf25c54267baeac047fe9788d0e197738452', '0.0076413325380180405'),
    'p10_paper': ({'payload.mass_kg': 10.0, 'estimator.mode': 'paper', 'disturbance.seed': 3},
                  '30efd4ad27ee199b70e1c3ccb1e323b3752aa307', '0.006273496719182083'),
    'p10_45': ({'payload.mass_kg': 10.0, 'payload.com_x_m': -0.1, 'trajectory.period_s': 45.0},
               'ebb6d30d2706851a4bba6ecf08d55764fa89eef0', '0.007360225823159132'),
}


@pytest.mark.skipif(not _jit.ENABLED, reason='recorded with the numba kernels')
@pytest.mark.parametrize('case', sorted(BEFORE))
def test_feedforward_none_is_todays_pi_bit_for_bit(case: str) -> None:
    overrides, sha1, rms = BEFORE[case]
    log = simulate(Scenario().with_overrides({**overrides, 'controller.feedforward': 'none'}))
    digest = hashlib.sha1()
    for a in (log.true_state, log.voltage_v, log.joint_vel_rad_s):
        digest.update(np.ascontiguousarray(a).tobytes())
    assert digest.hexdigest() == sha1
    assert repr(summarise(log, 12.0)['tracking_rms_m']) == rms


@pytest.mark.parametrize('payload', [0.0, 12.0])
def test_feedforward_voltage_is_eq24_with_the_motor(payload: float) -> None:
    """The currents of the feedforward voltages give the plant exactly the asked dv/dt and dw/dt."""
    motor, robot = MotorParams(), RobotParams()
    pl = PayloadParams(mass_kg=payload, com_x_m=-0.1)
    body = BodyConstants.build(motor, robot, pl)
    cs = np.zeros(CS_SIZE)
    fac = adaptive_constants(ControllerParams())
    props_j = robot.inertia_kg_m2 + pl.mass_kg * pl.com_x_m**2
    ff.model_into_state(cs, CS_MEFF, payload, props_j, body.d_m, fac)
    v, w, a, alpha = 1.2, 0.4, 0.15, -0.3
    e_r, e_l = ff.feedforward_voltages(v, w, a, alpha, cs[CS_MEFF], cs[CS_MEFF + 1], cs[CS_MEFF + 2], body.r, body.sep,
                                       motor.resistance_ohm, motor.gear_ratio * motor.back_emf_constant_v_s_per_rad,
                                       1.0 / body.torque_per_a, body.wheel_viscous, 1.0, 1.0)
    w_r, w_l = (v + body.sep * w / 2) / body.r, (v - body.sep * w / 2) / body.r
    i_r = (e_r - body.emf_per_rad_s * w_r) / body.resistance_ohm
    i_l = (e_l - body.emf_per_rad_s * w_l) / body.resistance_ohm
    state = np.array([0.0, 0.0, 0.0, v, w, i_r, i_l, 0.0, 0.0])
    d = derivatives(state, (e_r, e_l), (0.0, 0.0), body)
    assert d[3] == pytest.approx(a, rel=1e-9)
    assert d[4] == pytest.approx(alpha, rel=1e-9)
    assert abs(d[5]) < 1e-9 and abs(d[6]) < 1e-9  # steady current: di/dt = 0
    # At rest acceleration the feedforward is the steady-state voltage of the model.
    steady = ff.feedforward_voltages(v, w, 0.0, 0.0, cs[CS_MEFF], cs[CS_MEFF + 1], cs[CS_MEFF + 2], body.r, body.sep, motor.resistance_ohm,
                                     motor.gear_ratio * motor.back_emf_constant_v_s_per_rad,
                                     1.0 / body.torque_per_a, body.wheel_viscous, 1.0, 1.0)
    assert steady == pytest.approx(steady_state_voltages(v, w, body), rel=1e-12)


def test_exact_model_removes_the_pi_lag() -> None:
    """Noise-free, no payload: nominal feedforward is the true model, so the PI lag is gone."""
    base = {'disturbance.std_nm': 0.0, 'sim.duration_s': 30.0}
    none = summarise(simulate(Scenario().with_overrides(base), log_steps=True), 12.0)['tracking_rms_m']
    nominal = summarise(simulate(Scenario().with_overrides({**base, 'controller.feedforward': 'nominal'})),
                        12.0)['tracking_rms_m']
    assert none > 3e-3
    assert nominal < 1e-5


def _batch_rms(mode: str, overrides: dict, payloads=(10.0,), seeds=range(4)) -> np.ndarray:
    scs = [Scenario().with_overrides({'controller.feedforward': mode, 'payload.mass_kg': p, 'disturbance.seed': s,
                                      **overrides}) for p in payloads for s in seeds]
    return simulate_batch(scs).tracking_rms_m


@pytest.mark.parametrize('period', [60.0, 45.0])
def test_adaptive_beats_the_pi_alone_with_10kg_behind_the_axle(period: float) -> None:
    ov = {'payload.com_x_m': -0.1, 'trajectory.period_s': period}
    none, adaptive = _batch_rms('none', ov), _batch_rms('adaptive', ov)
    nominal = _batch_rms('nominal', ov)
    assert np.all(adaptive < 0.65 * none), adaptive / none
    assert np.all(adaptive < nominal), (adaptive, nominal)


@pytest.mark.parametrize(('period', 'seeds'), [(60.0, (90, 97)), (45.0, (7, 19, 57, 71))])
def test_adaptive_is_a_third_of_the_pi_alone_on_the_seeds_that_missed_it(period: float, seeds: tuple) -> None:
    """Issue 9's target, 10 kg at 0.1 m: the worst seeds before the robust estimator's early J_eff prior
    (0.34-0.36 of the PI alone on the 60 s eight, 0.43-0.49 on the 45 s one; with the prior off they
    still are)."""
    ov = {'payload.com_x_m': -0.1, 'trajectory.period_s': period}
    ratio = _batch_rms('adaptive', ov, seeds=seeds) / _batch_rms('none', ov, seeds=seeds)
    assert np.all(ratio < 1.0 / 3.0), ratio


@pytest.mark.parametrize('period', [60.0, 45.0])
def test_adaptive_with_the_paper_estimators_wild_estimates_is_never_worse(period: float) -> None:
    """Its excitation stays low, so adaptive shrinks toward the PI alone (at 15 kg even the nominal
    feedforward alone is worse than the PI, 1.04-1.22x)."""
    ov = {'estimator.mode': 'paper', 'payload.com_x_m': -0.1, 'trajectory.period_s': period}
    none = _batch_rms('none', ov, payloads=(0.0, 10.0, 15.0))
    adaptive = _batch_rms('adaptive', ov, payloads=(0.0, 10.0, 15.0))
    assert np.all(adaptive <= 1.1 * none), adaptive / none


def _adaptive(**pi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    params = ControllerParams(pi=PIParams(feedforward='adaptive', **pi))
    fac = adaptive_constants(params)
    return ff.initial_adaptive_state(fac), fac, np.zeros(CS_SIZE)


def test_adaptive_weighs_estimates_by_their_std_and_falls_back_to_nominal() -> None:
    fa, fac, cs = _adaptive(feedforward_payload_rate_kg_per_s=1000.0, feedforward_spread_time_s=0.0)
    j_nom = fac[ff.FAC_NOM + 1]
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    assert fa[ff.FA_REASON] == ff.REASON_NO_STD and fa[ff.FA_USED] == 0.0  # no std yet: nominal
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 5.0, 0.0, False)
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    # sharp estimate: used, its std widened for the reciprocal form (1 - 2 std/m_eff)
    m_eff = 10.0 + fac[ff.FAC_ROBOT_M] + fac[ff.FAC_EXTRA_M]
    std = 0.5 / (1.0 - 2.0 * 0.5 / m_eff)
    assert fa[ff.FA_USED] == pytest.approx(10.0 * 100.0 / (100.0 + std**2))
    ff.adapt_health(fa, fac, 3.0, 0.01, 0.01, 5.0, 0.0, False)  # wide interval: less used
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    std = 3.0 / (1.0 - 2.0 * 3.0 / m_eff)
    assert fa[ff.FA_USED] == pytest.approx(10.0 * 100.0 / (100.0 + std**2))
    ff.adapt_health(fa, fac, 0.6 * m_eff, 0.01, 0.01, 5.0, 0.0, False)  # the interval reaches c_m = 0: unused
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    assert fa[ff.FA_USED] == 0.0
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 0.0, 0.0, False)  # no excitation: nominal
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    assert fa[ff.FA_REASON] == ff.REASON_EXCITATION and fa[ff.FA_USED] == 0.0
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 5.0, 1.0, False)  # a change detected: nominal for the hold time
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    assert fa[ff.FA_REASON] == ff.REASON_CHANGE and fa[ff.FA_USED] == 0.0
    for _ in range(int(2.0 / 0.02) + 1):
        ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    assert fa[ff.FA_REASON] == ff.REASON_OK and fa[ff.FA_USED] > 9.9
    # Non-finite estimates never reach the model; the used values stay finite and in range.
    ff.adapt_values(fa, fac, cs, CS_MEFF, float('nan'), float('inf'), 0.0, 0.02)
    assert np.all(np.isfinite(cs)) and 0.0 <= fa[ff.FA_USED] <= fac[ff.FAC_HIGH]


def test_adaptive_is_rate_limited_clamped_and_distrusts_wandering_estimates() -> None:
    fa, fac, cs = _adaptive(feedforward_spread_time_s=0.0)
    ff.adapt_health(fa, fac, 0.1, 0.001, 0.001, 5.0, 0.0, False)
    ff.adapt_values(fa, fac, cs, CS_MEFF, 15.0, 5.0, 1.0, 0.5)  # 0.5 s at 5 kg/s
    assert fa[ff.FA_USED] == pytest.approx(2.5)
    for _ in range(100):
        ff.adapt_values(fa, fac, cs, CS_MEFF, 45.0, 5.0, 1.0, 0.5)
    assert fa[ff.FA_USED] == 20.0  # feedforward_max_payload_kg
    assert fa[ff.FA_USED + 1] == 2.0 and fa[ff.FA_USED + 2] == 0.2  # J_t and |d| bounds
    wander, fac_w, cs_w = _adaptive()
    ff.adapt_health(wander, fac_w, 0.1, 0.001, 0.001, 5.0, 0.0, False)
    steady, fac_s, cs_s = _adaptive()
    ff.adapt_health(steady, fac_s, 0.1, 0.001, 0.001, 5.0, 0.0, False)
    for k in range(1000):  # 20 s at 50 Hz: one estimate jumps between 5 and 25 kg, the other sits at 15
        ff.adapt_values(wander, fac_w, cs_w, CS_MEFF, 5.0 if (k // 50) % 2 else 25.0, fac_w[ff.FAC_NOM + 1], 0.0, 0.02)
        ff.adapt_values(steady, fac_s, cs_s, CS_MEFF, 15.0, fac_s[ff.FAC_NOM + 1], 0.0, 0.02)
    assert steady[ff.FA_USED] > 14.5
    assert wander[ff.FA_USED] < 10.0


def test_adaptive_shrinks_the_feedforward_toward_the_pi_alone_while_in_doubt() -> None:
    fa, fac, cs = _adaptive(feedforward_doubt_gain=0.25, feedforward_gain_rate_per_s=2.0)
    j_nom = fac[ff.FAC_NOM + 1]
    gain = lambda: cs[CS_MEFF + ff.GAIN_OFFSET]  # noqa: E731
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 0.2, 0.0, True)  # low excitation (paper figure): in doubt
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.1)
    assert gain() == pytest.approx(0.8)  # rate-limited from 1 at 2 /s
    for _ in range(10):
        ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.1)
    assert gain() == pytest.approx(0.25) and fa[ff.FA_REASON] == ff.REASON_EXCITATION
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 5.0, 0.0, False)  # excited: the estimates, at full gain
    for _ in range(4):
        ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.1)
    assert gain() == pytest.approx(1.0) and fa[ff.FA_REASON] == ff.REASON_OK
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 5.0, 1.0, False)  # a change detected: in doubt for the hold time
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.1)
    assert gain() == pytest.approx(0.8)
    # The gain scales the whole feedforward voltage in the controller step.
    params = ControllerParams(pi=PIParams(feedforward='adaptive'))
    full, half = WheelController(params), WheelController(params)
    half.state[CS_MEFF + ff.GAIN_OFFSET] = 0.5
    full.step(1.0, 0.5, 0.0, 0.0)
    half.step(1.0, 0.5, 0.0, 0.0)
    assert half.state[CS_FF_R : CS_FF_L + 1] == pytest.approx(0.5 * full.state[CS_FF_R : CS_FF_L + 1])
    assert np.all(full.state[CS_FF_R : CS_FF_L + 1] != 0.0)
    assert half.model_in_use()['gain'] == 0.5


@pytest.mark.parametrize('mode', ['back_calculation', 'conditional'])
def test_anti_windup_holds_with_feedforward(mode: str) -> None:
    """A 0 -> 2 m/s step that saturates: with feedforward in the loop the integrator does not wind up."""
    plant_params = PlantParams(disturbance=DisturbanceParams(std_nm=0.0))
    limits = LimitParams(linear_has_acceleration_limits=False, linear_max_velocity_mps=3.0)
    overshoot = {}
    for feed in ('nominal', 'none'):
        plant = Plant(plant_params, initial_state(plant_params, 0, 0, 0, 0, 0))
        tracking = 100.0 if feed == 'none' else 0.0  # the PI alone barely protected, as reference
        ctrl = WheelController(ControllerParams(pi=PIParams(anti_windup=mode if feed == 'nominal' else
                                                            'back_calculation', feedforward=feed,
                                                            tracking_time_s=tracking), limits=limits))
        speeds, peak = [], 0.0
        for _ in range(4000):
            e_r, e_l, _, _ = ctrl.step(2.0, 0.0, plant.meas[MEAS_VEL_R], plant.meas[MEAS_VEL_L])
            peak = max(peak, abs(plant.step(e_l, e_r)[0]))
            speeds.append(plant.state[3])
        overshoot[feed] = max(speeds) - 2.0
        if feed == 'nominal':
            assert peak == 12.0
            assert abs(speeds[-1] - 2.0) < 1e-3
    assert overshoot['nominal'] < 0.02
    assert overshoot['none'] > 5 * max(overshoot['nominal'], 0.01)


@pytest.mark.parametrize('seed', [0, 2])
def test_payload_change_0_to_15kg_mid_run(seed: int) -> None:
    """Streaming loop (as the live graph), 0 -> 15 kg at 30 s: adaptive better on the whole run and within
    1.10x of the PI alone in every 5 s window, the last included. Over 100 seeds (bench_adaptive --tables
    change) 99 pass; seed 97 is 1.21x in the last window, where the PI alone's error, periodic with the
    lap, passes near zero at the end of the lap while adaptive keeps the lateral offset taken in the 2-6 s
    after the change, when the estimator's m d is still low (docs/feedforward.md, issue 9)."""
    from evarobot_lowlevel.sim.streaming import run_streaming, window_rms

    runs = {mode: run_streaming(Scenario().with_overrides({'controller.feedforward': mode, 'disturbance.seed': seed}),
                                ((30.0, 15.0),)) for mode in ('none', 'adaptive')}
    total = {m: float(np.sqrt(np.mean(r.error_m**2))) for m, r in runs.items()}
    assert total['adaptive'] < 0.5 * total['none'], total
    ratio = window_rms(runs['adaptive'], 5.0) / window_rms(runs['none'], 5.0)
    assert len(ratio) == 12
    assert np.all(ratio <= 1.1), ratio
    used = runs['adaptive'].payload_used_kg
    assert used[29_000] < 1.0 and used[50_000] > 10.0  # the model follows the change


def test_excitation_thresholds_follow_the_reporting_estimator() -> None:
    """The robust and the paper estimator's excitation figures differ: each has its own threshold."""
    fa, fac, cs = _adaptive(feedforward_payload_rate_kg_per_s=1000.0, feedforward_spread_time_s=0.0)
    j_nom = fac[ff.FAC_NOM + 1]
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 0.2, 0.0, False)  # robust: 0.2 is well above its 0.001
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    assert fa[ff.FA_REASON] == ff.REASON_OK and fa[ff.FA_USED] > 9.9
    ff.adapt_health(fa, fac, 0.5, 0.01, 0.01, 0.2, 0.0, True)  # paper: below its 1.0
    ff.adapt_values(fa, fac, cs, CS_MEFF, 10.0, j_nom, 0.0, 0.02)
    assert fa[ff.FA_REASON] == ff.REASON_EXCITATION and fa[ff.FA_USED] == 0.0


def _md_of_both_numpy(c_m, c_d, c_t, c_j, var_cd, var_cj, r, sep, factor):
    """The readable form of extract.md_of_both: inverse-variance weights of the two m d values."""
    md_v, md_w = c_d / (r * c_m), c_j * sep / (2.0 * r * c_t)
    var_v, var_w = factor * var_cd / (r * c_m) ** 2, var_cj * (sep / (2.0 * r * c_t)) ** 2
    info_v = np.where(np.isfinite(var_v) & (var_v > 0.0), 1.0 / np.maximum(var_v, 1e-300), 0.0)
    info_w = np.where(np.isfinite(var_w) & (var_w > 0.0) & np.isfinite(md_w), 1.0 / np.maximum(var_w, 1e-300), 0.0)
    total = info_v + info_w
    md = np.where(total > 0.0, (info_v * md_v + info_w * np.where(info_w > 0.0, md_w, 0.0)) / np.maximum(total, 1e-300),
                  md_v)
    return md, np.where(total > 0.0, 1.0 / np.maximum(total, 1e-300), var_v)


def test_m_d_of_both_equations_kernel_matches_the_readable_form() -> None:
    """extract.md_of_both (the kernel sim/feed.py calls per estimate, combined_md per row) is the NumPy form."""
    from evarobot_lowlevel.estimation.extract import FORWARD_MD_VAR_FACTOR, combined_md, md_of_both

    rng = np.random.default_rng(3)
    r, sep, n = 0.05, 0.3, 200
    c_m, c_t = rng.uniform(0.2, 2.0, n), rng.uniform(1.0, 20.0, n)
    c_d, c_j = rng.normal(0.0, 0.05, n), rng.normal(0.0, 1.0, n)
    var_cd, var_cj = 10.0 ** rng.uniform(-8, 0, n), 10.0 ** rng.uniform(-6, 2, n)
    var_cj[rng.random(n) < 0.1] = np.inf
    var_cd[:5] = np.nan  # the forward equation's variance missing: the yaw value stands
    ref_md, ref_var = _md_of_both_numpy(c_m, c_d, c_t, c_j, var_cd, var_cj, r, sep, FORWARD_MD_VAR_FACTOR)
    md, var = combined_md(c_m, c_d, c_t, c_j, var_cd, var_cj, r, sep)
    assert md.shape == var.shape == (n,)
    assert np.allclose(md, ref_md, rtol=1e-12, atol=1e-15) and np.allclose(var, ref_var, rtol=1e-12)
    for i in range(n):
        md_k, var_k = md_of_both(c_m[i], c_d[i], c_t[i], c_j[i], var_cd[i], var_cj[i], r, sep)
        assert md_k == pytest.approx(ref_md[i], rel=1e-12, abs=1e-15) and var_k == pytest.approx(ref_var[i], rel=1e-12)
    # the combination lies between the two equations' values and is at least as precise as either
    md_v, md_w = c_d / (r * c_m), c_j * sep / (2.0 * r * c_t)
    both = np.isfinite(var_cj) & np.isfinite(var_cd)
    assert np.all((np.minimum(md_v, md_w) - 1e-12 <= md) & (md <= np.maximum(md_v, md_w) + 1e-12) | ~both)
    assert np.all(var[both] <= FORWARD_MD_VAR_FACTOR * var_cd[both] / (r * c_m[both]) ** 2 * (1 + 1e-12))
    yaw_only = np.isnan(var_cd) & np.isfinite(var_cj)
    assert yaw_only.any() and np.allclose(md[yaw_only], md_w[yaw_only], rtol=1e-12)


def test_forward_equation_m_d_counts_with_its_variance_inflated() -> None:
    """Equal variances of m d in both equations: the forward one gets weight 1 / (1 + factor)."""
    from evarobot_lowlevel.estimation.extract import FORWARD_MD_VAR_FACTOR, combined_md

    r, sep, c_m, c_t = 0.05, 0.3, 1.0, 10.0
    md_v, md_w, var_md = 2.0, 1.0, 0.01
    c_d, c_j = md_v * r * c_m, md_w * 2.0 * r * c_t / sep
    var_cd, var_cj = var_md * (r * c_m) ** 2, var_md * (2.0 * r * c_t / sep) ** 2
    md, var = combined_md(np.array([c_m]), np.array([c_d]), np.array([c_t]), np.array([c_j]), np.array([var_cd]),
                          np.array([var_cj]), r, sep)
    k = FORWARD_MD_VAR_FACTOR
    assert k > 1.0
    assert md[0] == pytest.approx((md_v + k * md_w) / (1.0 + k), rel=1e-12)
    assert var[0] == pytest.approx(var_md * k / (1.0 + k), rel=1e-12)


def test_spread_is_kept_through_a_detected_change() -> None:
    """An estimate that jumps to a new payload at a detected change counts as wandering: held back, then
    trusted as the spread fades (feedforward_spread_time_s 10 s)."""
    fa, fac, cs = _adaptive(feedforward_payload_rate_kg_per_s=1000.0)
    j_nom = fac[ff.FAC_NOM + 1]
    ff.adapt_health(fa, fac, 0.1, 0.001, 0.001, 5.0, 0.0, False)
    for _ in range(500):  # 10 s at 0 kg
        ff.adapt_values(fa, fac, cs, CS_MEFF, 0.0, j_nom, 0.0, 0.02)
    ff.adapt_health(fa, fac, 0.1, 0.001, 0.001, 5.0, 1.0, False)  # a change detected: the estimate jumps
    used = []
    for _ in range(3000):  # 60 s at 50 Hz
        ff.adapt_values(fa, fac, cs, CS_MEFF, 15.0, j_nom, 0.0, 0.02)
        used.append(fa[ff.FA_USED])
    assert used[10] == 0.0  # nominal while the change is in progress (0.5 s)
    # the std alone would give 15 * 100 / 100.01 at once; the jump's spread holds it back for seconds
    assert max(used[50:1000]) < 13.0 and min(used[50:1000]) < 10.5
    assert used[-1] > 14.5  # and it fades
