"""Real robot sensors (issue 7): encoder edges and driver speed, joint_states rates, stamp noise, no effort.

Each sensor configuration of the issue on a few seeds (the 100-seed study is bench/bench_sensors.py),
the streaming estimator against the simulator on irregular stamps, the stamp clock tracker, and bad
parameters refused by the CLI with one line and exit code 2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import evarobot
from dds_domains import free_domain
from evarobot_lowlevel.estimation.estimator import Estimator
from evarobot_lowlevel.estimation.stamps import clock_gains, clock_step
from evarobot_lowlevel.model.encoder import DS_LEFT, METHOD_DIFFERENCE, METHOD_MT, encoder_wheel
from evarobot_lowlevel.sim import kernel as sk
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate

ENC = {'encoder.counts_per_rev': 2464}
PAYLOADS_SEEDS = [(0.0, 1), (4.0, 2), (7.0, 3), (10.0, 4)]


def _batch(overrides: dict):
    scs = [Scenario().with_overrides({**overrides, 'payload.mass_kg': p, 'disturbance.seed': s})
           for p, s in PAYLOADS_SEEDS]
    return scs, simulate_batch(scs)


@pytest.fixture(scope='module')
def ideal():
    """The ideal-encoder 1 kHz runs of the same seeds and payloads."""
    return _batch({})[1]


def _check(overrides: dict, late_s: float, jt_tol: float, ideal_batch) -> None:
    scs, batch = _batch(overrides)
    inside = 0
    for i, (sc, est) in enumerate(zip(scs, batch.estimates)):
        truth = sc.plant().mass_properties()
        assert batch.tracking_rms_m[i] <= 1.5 * ideal_batch.tracking_rms_m[i], (i, batch.tracking_rms_m[i])
        assert batch.saturated_share[i] < 0.01
        late = est.time_s >= late_s
        assert np.max(np.abs(est.payload_kg[late] - sc.payload.mass_kg)) <= 0.5, (sc.payload.mass_kg, i)
        assert abs(est.inertia_kg_m2[-1] / truth.inertia_p_kg_m2 - 1.0) <= jt_tol, (sc.payload.mass_kg, i)
        inside += abs(est.payload_kg[-1] - sc.payload.mass_kg) <= 1.96 * est.mass_std_kg[-1]
        assert np.all(np.isfinite(est.payload_kg)) and np.all(est.mass_std_kg > 0.0)
    assert inside >= 3  # 95 % intervals: 4 of 4 expected, 3 allowed on a few seeds


def test_2464_counts_at_1khz_meet_the_targets(ideal) -> None:
    _check(ENC, 20.0, 0.20, ideal)


@pytest.mark.parametrize('encoder', [{}, ENC], ids=['ideal', '2464'])
def test_100hz_with_1ms_stamp_jitter_meets_the_targets(encoder, ideal) -> None:
    _check({**encoder, 'joint_states.rate_hz': 100.0, 'joint_states.stamp_jitter_s': 0.001}, 20.0, 0.20, ideal)


def test_no_effort_at_100hz_with_2464_counts_meets_the_targets(ideal) -> None:
    _check({**ENC, 'joint_states.rate_hz': 100.0, 'joint_states.effort': False}, 30.0, 0.25, ideal)


def test_count_difference_chatters_as_the_issue_measured() -> None:
    """The comparison method reproduces the problem: the PI saturates most of the time."""
    _, batch = _batch({**ENC, 'encoder.velocity_method': 'difference', 'sim.duration_s': 5.0})
    assert np.all(batch.saturated_share > 0.5)


def test_encoder_counts_motor_edges_and_mt_speed_is_the_mean_between_edges() -> None:
    """Readable reference: count = floor(theta / q); M/T = counts x q / time between the last edges."""
    cpr, h, speed = 2464.0, 1e-3, 7.3  # rad/s: about 2.9 counts per period
    q = 2 * math.pi / cpr
    for method in (METHOD_MT, METHOD_DIFFERENCE):
        ds = np.zeros(12)
        ds[DS_LEFT + 5] = speed
        for k in range(200):
            angle = speed * (k + 1) * h
            pos, vel = encoder_wheel(ds, DS_LEFT, angle, k * h, h, cpr, method, 0.0)
            assert pos == pytest.approx(math.floor(angle / q) * q, abs=1e-12)
            if method == METHOD_MT:
                assert vel == pytest.approx(speed, rel=1e-9)
            else:
                assert abs(vel - speed) < q / h + 1e-9
    # Slow wheel: no edge for many periods, the M/T speed is bounded by q / (time since the last edge).
    ds = np.zeros(12)
    ds[DS_LEFT + 5] = 1.0
    vel = 1.0
    for k in range(100):
        _, vel = encoder_wheel(ds, DS_LEFT, 0.2 * q, k * h, h, cpr, METHOD_MT, 1e-6)
    assert 0.0 <= vel <= q / (100 * h) + 1e-12


def test_stamp_tracker_recovers_sample_times_and_passes_exact_stamps() -> None:
    period = 0.01
    alpha, beta = clock_gains(1.0, period)
    rng = np.random.default_rng(3)
    true = np.arange(3000) * period
    true = np.delete(true, [500, 1700, 1701])  # lost samples
    stamps = true + rng.normal(0.0, 0.001, len(true))
    t_hat, p_hat, times = 0.0, period, [0.0]
    for s in stamps[1:] - stamps[0]:
        t_hat, p_hat = clock_step(t_hat, p_hat, s, alpha, beta, 1.0 / period)
        times.append(t_hat)
    err = np.diff(np.array(times)) - np.diff(true)
    assert np.std(err[200:]) < 1e-4  # raw stamp intervals: 1.4e-3
    t_hat, p_hat = 0.0, period
    for s in true[1:200]:
        t_hat, p_hat = clock_step(t_hat, p_hat, s, alpha, beta, 1.0 / period)
        assert t_hat == pytest.approx(s, abs=1e-12)


def test_streaming_estimator_on_irregular_stamps_without_effort_equals_the_simulator() -> None:
    """Estimator.update with stamps and wheel_voltage, fed the simulator's joint_states, ends where it ends."""
    sc = Scenario().with_overrides({**ENC, 'payload.mass_kg': 6.0, 'disturbance.seed': 5, 'sim.duration_s': 8.0,
                                    'joint_states.rate_hz': 100.0, 'joint_states.stamp_jitter_s': 0.001,
                                    'joint_states.effort': False})
    log = simulate(sc)
    js = log.joint_states
    est = Estimator(sc.estimator, sc.estimator_model())
    period_ns = int(round(sc.sim.control_period_s * 1e9))
    for row in js:
        stamp_ns = int(round(row[sk.J_STAMP] * 1e9))
        est.add_voltage(row[sk.J_VOLT], row[sk.J_VOLT + 1])
        k = max(0, stamp_ns // period_ns)
        v_ref, w_ref = log.cmd_vel[min(k, len(log.cmd_vel) - 1)]
        est.update(row[sk.J_VEL], row[sk.J_VEL + 1], None, None, v_ref, w_ref, stamp_ns=stamp_ns)
    final = est.estimate()
    assert final.samples == len(js) and final.torque_source == 'voltage'
    assert final.payload_kg == pytest.approx(log.estimates.payload_kg[-1], rel=1e-6, abs=1e-6)
    assert final.inertia_kg_m2 == pytest.approx(log.estimates.inertia_kg_m2[-1], rel=1e-6)
    assert final.input_rate_hz == pytest.approx(100.0, rel=0.01)
    assert 0.0005 < est.stamp_jitter_s < 0.002


def test_estimator_rejects_stamps_that_go_back_and_samples_without_a_torque() -> None:
    sc = Scenario()
    est = Estimator(sc.estimator, sc.estimator_model())
    assert est.update(10.0, 10.0, 0.5, 0.5, 0.86, 0.0, stamp_ns=1_000_000)
    assert not est.update(10.0, 10.0, 0.5, 0.5, 0.86, 0.0, stamp_ns=1_000_000)  # same stamp
    assert not est.update(10.0, 10.0, None, None, 0.86, 0.0, stamp_ns=2_000_000)  # no effort, no voltage
    est.add_voltage(3.0, 3.0)
    assert est.update(10.0, 10.0, None, None, 0.86, 0.0, stamp_ns=2_000_000)
    assert est.rejected == 2 and est.samples == 2


def test_summary_reports_the_sensors_and_warns_when_too_coarse() -> None:
    from evarobot_lowlevel.sim.summary import summarise

    sc = Scenario().with_overrides({**ENC, 'encoder.velocity_method': 'difference', 'joint_states.rate_hz': 20.0,
                                    'joint_states.effort': False, 'sim.duration_s': 1.0})
    s = summarise(simulate(sc), 12.0)
    assert s['velocity_method'] == 'difference' and s['joint_states_rate_hz'] == 20.0
    assert s['torque_source'] == 'voltage'
    text = ' '.join(s['sensor_warnings'])
    assert 'count difference' in text and '20 Hz' in text
    assert not summarise(simulate(Scenario().with_overrides({**ENC, 'sim.duration_s': 1.0})), 12.0)['sensor_warnings']


@pytest.mark.parametrize(('args', 'needle'), [
    (['--joint-states-rate', '0'], '--joint-states-rate: joint_states.rate_hz = 0.0 is invalid'),
    (['--stamp-jitter', '-0.001'], '--stamp-jitter: joint_states.stamp_jitter_s = -0.001 is invalid'),
    (['--counts-per-rev', '2466'], '--counts-per-rev: encoder.counts_per_rev = 2466 is invalid: must be a '
                                   'multiple of 4'),
])
def test_bad_sensor_parameters_are_refused_with_one_line(args: list[str], needle: str) -> None:
    res = evarobot('sim', '--duration', '0.1', *args, domain=free_domain())
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert 'Traceback' not in res.stderr


def test_counts_not_a_multiple_of_4_pass_without_quadrature() -> None:
    sc = Scenario().with_overrides({'encoder.counts_per_rev': 2466, 'encoder.quadrature': False})
    assert sc.encoder.counts_per_rev == 2466


def test_estimate_on_a_100hz_bag_without_effort_reproduces_the_recorded_estimates(tmp_path) -> None:
    from evarobot_lowlevel.bag.reader import read_bag

    bag, out = tmp_path / 'sim100', tmp_path / 'est100'
    flags = ['--duration', '3', '--payload', '10', '--joint-states-rate', '100', '--effort', 'false',
             '--counts-per-rev', '2464', '--stamp-jitter', '0']
    res = evarobot('sim', *flags, '--bag', bag, domain=free_domain(), timeout=300)
    assert res.returncode == 0, res.stderr
    res = evarobot('estimate', bag, '--out', out, '--no-progress', domain=free_domain(), timeout=300)
    assert res.returncode == 0, res.stderr
    assert 'no effort' in res.stdout and 'joint_states.rate_hz = 100' in res.stdout
    topic = '/estimator/payload_mass'
    old, new = read_bag(bag, [topic, '/joint_states']), read_bag(out, [topic])
    assert old.topics['/joint_states'].count == 301
    assert old.topics['/joint_states'].cols['effort'].shape[1] == 0
    np.testing.assert_array_equal(new.topics[topic].t_ns, old.topics[topic].t_ns)
    np.testing.assert_allclose(new.topics[topic].cols['data'], old.topics[topic].cols['data'], rtol=1e-9, atol=1e-9)
