"""Excitation on demand (trajectory/excitation.py): off changes nothing, always adds the signal within the
limits, auto switches on while the estimate needs it and fades out; batch and runs in pieces agree."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.sim import kernel as sk
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper, prepare, simulate
from evarobot_lowlevel.sim.summary import summarise
from evarobot_lowlevel.trajectory import TC_SIZE, TrajectoryParams, velocities
from evarobot_lowlevel.trajectory.excitation import frequencies_hz, multisine

BASE = {'sim.duration_s': 5.0, 'payload.mass_kg': 4.0, 'payload.changes': '3.0:7.0'}
# Taken from the loop without excitation (before it existed), 5 s of BASE: final payload, its std and J_t,
# the summary's tracking sums, a hash of the true state, cmd_vel and the payload estimate; batch mode (seeds
# 1, 2): final payloads, tracking RMS and a hash of the estimates and tracking figures. The robust std taken
# again when its prior share became the data's pull (sums.pulled_prior_var) and its score variance took the
# instruments' lags (hac). The std is compared to 1e-12, not in the hash: it is computed from the loop's
# snapshots by kernels whose machine code depends on the order they are compiled in (a fresh process and
# one that loads the cache differ in its last bits; the loop's own results do not). The robust hash taken again
# when `robust.curvature_correction` entered the estimator's update (off: its code in the inlined update moved
# the last bits of the published payload at 2 of the 251 estimates; the final payload, J_t and the sums stay).
BEFORE = {
    'paper': ((24.89174140682126, 3.3670679682168703, 0.7643180711704223), '865541b73b52b56a',
              (28.435392364968827, 31.98810423698253), (0.0013959584569795277, 0.0013899182062148021),
              '93e41f73dd6edc66'),
    'robust': ((7.42089801467438, 0.8953591281678489, 0.2877999910495692), 'a093fe789248f05f',
               (7.190642644592961, 6.362276400582436), (0.0013959584569795277, 0.0013899182062148021),
               '239959c10e74714f'),
}
SUMS_BEFORE = [0.009926335900389256, 0.002922004842241147, 0.0]


def digest(arrays: list) -> str:
    """Short hash of float64 arrays, bit for bit."""
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]


def reference_velocities(sc: Scenario, times: np.ndarray) -> np.ndarray:
    """(v, w) of the reference alone at `times`."""
    return velocities(times, prepare(sc).tc[:TC_SIZE])


@pytest.mark.timeout(300)
@pytest.mark.parametrize('mode', ['paper', 'robust'])
def test_off_reproduces_the_loop_without_excitation_bit_for_bit(mode: str) -> None:
    final, single_hash, batch_payload, batch_rms, batch_hash = BEFORE[mode]
    sc = Scenario().with_overrides({**BASE, 'estimator.mode': mode})
    assert sc.trajectory.excitation == 'off'  # the default
    log = simulate(sc)
    e = log.estimates
    assert (float(e.payload_kg[-1]), float(e.inertia_kg_m2[-1])) == (final[0], final[2])
    assert float(e.mass_std_kg[-1]) == pytest.approx(final[1], rel=1e-12)
    assert log.scenario['summary_raw'][:3] == SUMS_BEFORE
    assert digest([log.true_state, log.cmd_vel, e.payload_kg]) == single_hash
    assert not np.any(log.excitation_gate)
    b = simulate_batch([sc.with_overrides({'disturbance.seed': s}) for s in (1, 2)])
    assert tuple(float(x.payload_kg[-1]) for x in b.estimates) == batch_payload
    assert tuple(float(x) for x in b.tracking_rms_m) == batch_rms
    assert digest([x.payload_kg for x in b.estimates] + [b.tracking_rms_m, b.tracking_max_m]) == batch_hash
    assert not np.any(b.excitation_active_s) and not np.any(b.excitation_gate_integral_s)


@pytest.mark.timeout(60)
def test_the_multisine_is_in_its_band_at_its_peak() -> None:
    params = TrajectoryParams(excitation='always')
    f_v, f_w = frequencies_hz(4, params.excitation_band_low_hz, params.excitation_band_high_hz)
    assert f_v.min() == pytest.approx(2.0) and f_w.max() == pytest.approx(4.0)
    assert not set(np.round(f_v, 9)) & set(np.round(f_w, 9))  # no shared frequency
    assert params.excitation_w_radps == 0.0  # v only by default (docs/studies/excitation.md)
    xc = prepare(Scenario().with_overrides({'trajectory.excitation': 'always',
                                            'trajectory.excitation_w_radps': 0.1})).tc[TC_SIZE:]
    period = 1.0 / (f_w[1] - f_w[0]) * 2.0  # the channels' common period
    ex = np.array([multisine(t, xc) for t in np.linspace(0.0, period, 20001)])
    assert np.max(np.abs(ex[:, 0])) == pytest.approx(params.excitation_v_mps, rel=1e-3)
    assert np.max(np.abs(ex[:, 1])) == pytest.approx(0.1, rel=1e-3)
    assert abs(np.mean(ex[:, 0])) < 1e-6 and abs(np.mean(ex[:, 1])) < 1e-6  # zero mean: no drift along the path
    with pytest.raises(ParameterError, match='excitation_band_low_hz'):
        TrajectoryParams(excitation_band_low_hz=5.0, excitation_band_high_hz=4.0)
    assert TrajectoryParams(excitation=False).excitation == 'off'  # YAML 1.1's unquoted off


@pytest.mark.timeout(300)
def test_always_adds_the_stated_amplitude_within_the_limits() -> None:
    sc = Scenario().with_overrides({**BASE, 'trajectory.excitation': 'always', 'trajectory.excitation_w_radps': 0.1})
    log = simulate(sc)
    extra = log.cmd_vel - reference_velocities(sc, log.time_s)
    v_only = simulate(sc.with_overrides({'trajectory.excitation_w_radps': 0.0}))  # the default: w_ref untouched
    assert np.max(np.abs(v_only.cmd_vel[:, 1] - reference_velocities(sc, v_only.time_s)[:, 1])) <= 1e-12
    assert np.array_equal(v_only.cmd_vel[:, 0], log.cmd_vel[:, 0])  # the v channel does not depend on w
    assert np.all(log.excitation_gate == 1.0)
    peak_v = sc.trajectory.excitation_v_mps
    assert 0.95 * peak_v < np.max(np.abs(extra[:, 0])) <= peak_v + 1e-12
    assert 0.95 * 0.1 < np.max(np.abs(extra[:, 1])) <= 0.1 + 1e-12
    off = simulate(sc.with_overrides({'trajectory.excitation': 'off'}))
    assert not np.array_equal(log.estimates.payload_kg, off.estimates.payload_kg)
    s = summarise(log, sc.motor.supply_voltage_v)
    assert s['excitation_active_s'] == pytest.approx(5.001) and s['excitation_gate_integral_s'] == pytest.approx(5.001)
    assert s['tracking_rms_excited_m'] == pytest.approx(s['tracking_rms_m'])
    # A line at 1.89 m/s, under the 0.95 x 2 m/s the reference may use: the sum is cut there, never lowered
    # below the reference.
    line = sc.with_overrides({'trajectory.kind': 'line', 'trajectory.speed_mps': 1.89, 'payload.changes': ''})
    v = simulate(line).cmd_vel[:, 0]
    assert np.max(v) == pytest.approx(1.9, abs=1e-12) and np.min(v) == pytest.approx(1.89 - peak_v, abs=2e-3)


@pytest.mark.timeout(300)
def test_auto_switches_on_at_the_start_off_when_good_and_on_after_a_change() -> None:
    sc = Scenario().with_overrides({'sim.duration_s': 60.0, 'trajectory.excitation': 'auto',
                                    'payload.mass_kg': 2.0, 'payload.changes': '40.0:8.0'})
    log = simulate(sc)
    gate, t = log.excitation_gate, log.time_s
    est = log.estimates
    assert gate[0] == 1.0
    # It falls once the std is below the target (decided at 1 Hz), and is 0 soon after.
    first_fall = int(np.argmax(gate < 1.0))
    assert 0 < first_fall and t[first_fall] < 40.0
    std_then = np.interp(t[first_fall] - 1e-3, est.time_s, est.mass_std_kg)
    assert std_then <= sc.estimator.target_payload_std_kg
    assert np.all(np.diff(gate[first_fall: first_fall + 500]) < 0.0)  # the first-order fade
    assert np.any(gate[first_fall: int(40.0 / log.period_s)] == 0.0)
    # Back on after the change (the candidate is open), within a few seconds.
    after = t >= 40.0
    on_again = t[after][np.argmax(gate[after] == 1.0)]
    assert gate[after].max() == 1.0 and on_again < 45.0
    s = summarise(log, sc.motor.supply_voltage_v)
    assert 0.0 < s['excitation_active_s'] < 60.0


@pytest.mark.timeout(300)
def test_batch_and_runs_in_pieces_equal_one_run_with_excitation() -> None:
    # 8 s at the default disturbance: on from the start, fading out after about 4 s.
    scenarios = [Scenario().with_overrides({'sim.duration_s': 8.0, 'trajectory.excitation': 'auto',
                                            'disturbance.seed': s, 'payload.mass_kg': kg})
                 for s, kg in ((1, 2.0), (2, 6.0))]
    batch = simulate_batch(scenarios, log_rate_hz=50.0)
    for i, sc in enumerate(scenarios):
        single = simulate(sc)
        assert np.allclose(batch.estimates[i].payload_kg, single.estimates.payload_kg, rtol=1e-12, atol=1e-12)
        s = summarise(single, sc.motor.supply_voltage_v)
        assert batch.tracking_rms_m[i] == pytest.approx(s['tracking_rms_m'], rel=1e-9)
        assert batch.excitation_active_s[i] == pytest.approx(s['excitation_active_s'], abs=1e-9)
        assert batch.excitation_gate_integral_s[i] == pytest.approx(s['excitation_gate_integral_s'], rel=1e-9)
        assert batch.tracking_rms_excited_m[i] == pytest.approx(s['tracking_rms_excited_m'], rel=1e-9)
    whole = simulate(scenarios[0])
    assert whole.excitation_gate[0] == 1.0 and 0.0 < whole.excitation_gate.min() < 0.5
    run = Stepper(scenarios[0])
    for k in (1234, 4000, 4001, 5500, 6000, run.steps + 1):  # across the 1 Hz decisions and inside the fade
        run.advance(k)
    pieces = run.log()
    assert np.array_equal(pieces.excitation_gate, whole.excitation_gate)
    assert np.array_equal(pieces.cmd_vel, whole.cmd_vel)
    assert np.array_equal(pieces.estimates.payload_kg, whole.estimates.payload_kg)
    assert run.loop[sk.LP_GATE] == whole.excitation_gate[-1]


@pytest.mark.timeout(300)
def test_auto_asks_on_the_estimates_own_std_the_recent_windows_with_hysteresis_and_a_young_candidate() -> None:
    from evarobot_lowlevel.estimation.robust.layout import BS_CAND
    from evarobot_lowlevel.sim.feed import (EO_SIZE, EO_STD, WISH_OFF, WISH_ON, WISH_RECENT, estimate_physical,
                                            excitation_wanted, recent_payload_std)
    from evarobot_lowlevel.trajectory.excitation import XC_CAND_BLOCKS, XC_RECENT_STD, XC_TARGET_STD
    sc = Scenario().with_overrides({'sim.duration_s': 40.0, 'trajectory.excitation': 'off', 'disturbance.seed': 3,
                                    'disturbance.std_nm': 0.1, 'payload.mass_kg': 3.0, 'payload.changes': '25:6'})
    run = Stepper(sc, log_steps=False)
    st, em, xc = run.prep.est, run.prep.em, run.prep.tc[TC_SIZE:].copy()
    out, work = np.zeros(EO_SIZE), np.zeros(EO_SIZE)

    def wanted(target: float, on: float, off: float, was: float, cand_blocks: float = 0.0) -> float:
        xc[XC_TARGET_STD], xc[XC_RECENT_STD], xc[XC_RECENT_STD + 1] = target, on, off
        xc[XC_CAND_BLOCKS] = cand_blocks
        return excitation_wanted(False, st.paper, st.block, st.eq_v, st.eq_w, st.rc, em, xc, was, work)

    widened = candidates = 0
    for s in range(10, 41):
        run.advance(s * 1000)
        assert estimate_physical(False, st.paper, st.block, st.eq_v, st.eq_w, st.rc, em, True, out)
        own, recent = recent_payload_std(st.block, st.eq_v, st.rc, em)
        assert 0.0 < own < 1.0 and 0.0 < recent < 1.0
        age = st.block[BS_CAND]
        if age > 0.0:  # a young candidate asks, an old one not (the stds' thresholds out of reach)
            candidates += 1
            assert wanted(1e3, 0.0, 0.0, WISH_OFF) == wanted(1e3, 0.0, 0.0, WISH_OFF, age) == WISH_ON
            assert wanted(1e3, 0.0, 0.0, WISH_OFF, age - 1.0) == WISH_OFF
            # the recent window's hysteresis holds through a candidate, and a candidate's wish is no hold
            assert wanted(1e3, recent * 1.01, recent * 0.99, WISH_RECENT, age - 1.0) == WISH_RECENT
            assert wanted(1e3, recent * 1.01, recent * 0.99, WISH_ON, age - 1.0) == WISH_OFF
            continue
        assert own <= out[EO_STD] * (1.0 + 1e-12)  # the published interval: own, or wider by the drift check
        widened += out[EO_STD] > 1.01 * own
        assert wanted(own * 0.99, 0.0, 0.0, WISH_OFF) == WISH_ON and wanted(own * 1.01, 0.0, 0.0, WISH_ON) == WISH_OFF
        assert wanted(own * 1.01, recent * 0.99, 0.0, WISH_OFF) == WISH_RECENT
        assert wanted(own * 1.01, recent * 1.01, 0.0, WISH_OFF) == WISH_OFF
        # hysteresis: on while the recent window's rule wanted it before, not while another rule did
        assert wanted(own * 1.01, recent * 1.01, recent * 0.99, WISH_RECENT) == WISH_RECENT
        assert wanted(own * 1.01, recent * 1.01, recent * 0.99, WISH_ON) == WISH_OFF
        assert wanted(own * 1.01, recent * 1.01, recent * 1.001, WISH_RECENT) == WISH_OFF
    assert widened >= 1 and candidates >= 1  # the drift check widened the interval; the change opened a candidate


@pytest.mark.timeout(300)
def test_auto_stays_off_at_the_default_disturbance_and_on_at_a_high_one() -> None:
    active_after_10_s = []
    for std_nm in (0.05, 0.1):
        sc = Scenario().with_overrides({'sim.duration_s': 60.0, 'trajectory.excitation': 'auto',
                                        'disturbance.std_nm': std_nm, 'payload.mass_kg': 5.0, 'disturbance.seed': 4})
        gate = simulate(sc).excitation_gate
        active_after_10_s.append(float(np.mean(gate[10000:] > 0.5)))
    low, high = active_after_10_s
    # The recent window's std: about 0.17 kg at 0.05 N m without excitation (under the 0.25 kg that
    # switches it on), about 0.34 kg at 0.1 N m (over it), and 0.15 with it on (over the 0.12 kg to stay on).
    assert low < 0.05 and high > 0.8
