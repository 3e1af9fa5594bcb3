"""Robust estimator on rough floors, slow trajectories and payload changes (issue 8).

Each case of the study (bench/bench_robust.py) on a few seeds, a false-alarm test over many seeds,
payload changes both ways, the kernels against their readable formulation, and the CLI.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from evarobot_lowlevel.estimation.robust import estimator as rb
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import sums as rs
from evarobot_lowlevel.estimation.robust import change as robust_change
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.summary import payload_figures, settled, truth_at

# overrides, settled from (s), bound (kg) that every one of 100 bench seeds met (bench/bench_robust.py);
# the targets are 0.5 kg (first four) and 1.0 kg (last two): met by the default case only.
CASES = {
    'default': ({}, 20.0, 0.5),
    'std 0.1 N m': ({'disturbance.std_nm': 0.1}, 20.0, 1.0),
    'held 50 ms': ({'disturbance.sample_time_s': 0.05}, 20.0, 1.0),
    'eight 120 s': ({'trajectory.period_s': 120.0}, 30.0, 2.0),
    'std 0.2 N m': ({'disturbance.std_nm': 0.2}, 20.0, 2.0),
    'held 200 ms': ({'disturbance.sample_time_s': 0.2}, 20.0, 2.0),
}


def _batch(overrides: dict, payloads, seeds):
    scenarios = [Scenario().with_overrides({**overrides, 'payload.mass_kg': p, 'disturbance.seed': s})
                 for p, s in zip(payloads, seeds)]
    return scenarios, simulate_batch(scenarios)


@pytest.mark.parametrize('case', list(CASES))
def test_each_case_holds_its_target_on_a_few_seeds(case: str) -> None:
    overrides, from_s, tol = CASES[case]
    scenarios, batch = _batch(overrides, (0.0, 4.0, 10.0), (11, 12, 13))
    for sc, est, truth in zip(scenarios, batch.estimates, batch.true_inertia):
        late = est.time_s >= from_s
        err = np.abs(est.payload_kg - sc.payload.mass_kg)[late]
        assert err.max() <= tol, (case, sc.payload.mass_kg, err.max())
        # never the prior: a 10 kg payload is never reported as (near) 0 kg
        if sc.payload.mass_kg == 10.0:
            assert est.payload_kg[late].min() > 10.0 - tol
        if case == 'default':
            assert int(est.changes[-1]) == 0
        assert np.all(np.isfinite(est.mass_std_kg)) and np.all(est.mass_std_kg > 0)


def test_no_false_changes_over_many_seeds_at_twice_the_default_disturbance() -> None:
    seeds = range(2000, 2060)
    scenarios, batch = _batch({'disturbance.std_nm': 0.1}, [10.0 * (i % 11) / 10 for i in range(60)], seeds)
    false = [payload_figures(e, t)['false_changes'] for e, t in zip(batch.estimates, batch.true_inertia)]
    assert sum(false) <= 1, false


@pytest.mark.parametrize('before, after', [(2.0, 8.0), (8.0, 2.0)])
def test_6_kg_change_both_ways_is_found_and_followed(before: float, after: float) -> None:
    """At 30 s of 60 s: found once, within 0.5 kg 12 s after (bench: 95th percentile 10.5 s), final <= 0.3 kg."""
    scenarios = [Scenario().with_overrides({'payload.mass_kg': before, 'payload.changes': f'30:{after}',
                                            'disturbance.seed': s}) for s in (21, 22)]
    batch = simulate_batch(scenarios)
    for est, truth in zip(batch.estimates, batch.true_inertia):
        assert [seg.payload_kg for seg in truth] == [before, after]
        err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
        assert err[(est.time_s >= 20.0) & (est.time_s < 30.0)].max() <= 0.5
        assert err[est.time_s >= 42.0].max() <= 0.5, (before, after)
        assert err[-1] <= 0.3
        # never through the prior: the output moves from the old value to the new one
        assert est.payload_kg[est.time_s >= 20.0].min() >= min(before, after) - 0.5
        figures = payload_figures(est, truth)
        assert figures['changes_detected'] == 1 and figures['false_changes'] == 0


@pytest.mark.parametrize('before, after', [(3.0, 4.0), (4.0, 3.0)])
def test_1_kg_change_both_ways_moves_the_estimate_without_the_prior(before: float, after: float) -> None:
    """1 kg is mostly not found in 30 s (docs/known_limits.md): the estimate still moves towards it and never via 0 kg."""
    scenarios = [Scenario().with_overrides({'payload.mass_kg': before, 'payload.changes': f'30:{after}',
                                            'disturbance.seed': s}) for s in (21, 22)]
    batch = simulate_batch(scenarios)
    for est, truth in zip(batch.estimates, batch.true_inertia):
        err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
        assert err[(est.time_s >= 20.0) & (est.time_s < 30.0)].max() <= 0.5
        assert err[-1] <= 0.7  # bench worst 0.66
        assert abs(est.payload_kg[-1] - before) > 0.3  # it has moved towards the new payload
        assert est.payload_kg[est.time_s >= 20.0].min() >= min(before, after) - 0.7


def test_a_single_run_with_a_schedule_equals_the_batch_and_reports_the_truth() -> None:
    sc = Scenario().with_overrides({'payload.mass_kg': 2.0, 'payload.changes': '3:8, 6.5:5',
                                    'sim.duration_s': 8.0, 'disturbance.seed': 4})
    log = simulate(sc)
    assert [(t.time_s, t.payload_kg) for t in log.true_inertia] == [(0.0, 2.0), (3.0, 8.0), (6.5, 5.0)]
    assert log.true_inertia[1].mass_kg == pytest.approx(sc.robot.mass_kg + 8.0)
    batch = simulate_batch([sc], log_rate_hz=50.0)
    assert np.allclose(batch.estimates[0].payload_kg, log.estimates.payload_kg, rtol=1e-12, atol=1e-12)
    # the change is in the plant: same run without the schedule differs after 3 s only
    plain = simulate(sc.with_overrides({'payload.changes': ''}))
    k = int(round(3.0 / sc.sim.control_period_s))
    assert np.array_equal(plain.joint_effort_nm[: k + 1], log.joint_effort_nm[: k + 1])
    assert not np.allclose(plain.joint_effort_nm[k + 2 :], log.joint_effort_nm[k + 2 :])


def test_settled_samples_and_false_changes_follow_their_definitions() -> None:
    from evarobot_lowlevel.sim.log import EstimateLog, TrueInertia

    t = np.arange(0.0, 60.0, 0.1)
    truth = [TrueInertia(0.0, 15.0, 0.0, 0.3, 2.0), TrueInertia(30.0, 16.0, 0.0, 0.3, 3.0)]
    mask = settled(truth, t)
    assert not mask[t < 20.0].any() and mask[(t >= 20.0) & (t < 30.0)].all()
    assert not mask[(t >= 30.0) & (t < 40.0)].any() and mask[t >= 40.0].all()
    changes = np.zeros_like(t)
    changes[t >= 25.0] = 1  # no true change in the 5 s before: false
    changes[t >= 33.0] = 2  # 3 s after the true change: a detection
    est = EstimateLog('robust', t, *[np.zeros_like(t)] * 11, changes)
    est.payload_kg = truth_at(truth, t) + 0.1
    est.mass_std_kg = np.full_like(t, 0.1)
    figures = payload_figures(est, truth)
    assert figures['changes_detected'] == 2 and figures['false_changes'] == 1
    assert figures['payload_max_abs_err_settled_kg'] == pytest.approx(0.1)
    assert figures['payload_coverage'] == 1.0


def test_candidate_wald_statistic_matches_numpy() -> None:
    from conftest import candidate_sums

    # The IV form of the candidate (change_carry off); the GMM form with carried information is
    # checked in test_robust_carry.py.
    rc, es, z, phi, y = candidate_sums({'estimator.robust.change.carry': False}, seed=5)
    es[rl.ES_OTHETA : rl.ES_OTHETA + 3] = (-0.1, 0.02, 0.3)
    p_old = np.diag([1e-4, 2e-4, 3e-4])
    es[rl.ES_OCOV : rl.ES_OCOV + 9] = p_old.ravel()
    es[rl.ES_SIGMA2], es[rl.ES_LRV] = 1e-4, 1.5
    wald = robust_change._candidate_wald(es, rc, rl.RC_EQ_V)
    lam = np.diag(es[rl.ES_LAM : rl.ES_LAM + 3])  # the prior's weight now (ES_LAM)
    a_inv = np.linalg.inv(z.T @ phi + lam)
    theta = a_inv @ (z.T @ y + lam @ es[rl.ES_OTHETA : rl.ES_OTHETA + 3])
    prior = np.diag(rc[rl.RC_EQ_V + 6 : rl.RC_EQ_V + 9])
    p_cand = 1.5e-4 * a_inv @ (z.T @ z) @ a_inv.T + a_inv @ lam @ prior @ lam @ a_inv.T
    d = theta - es[rl.ES_OTHETA : rl.ES_OTHETA + 3]
    assert np.allclose(es[rl.ES_CTHETA : rl.ES_CTHETA + 3], theta, rtol=1e-10)
    assert wald == pytest.approx(d @ np.linalg.solve(p_cand + p_old, d), rel=1e-8)


def test_sim_payload_change_flag_and_json_fields(cli_env: dict[str, str]) -> None:
    from conftest import PYTHON, ROOT

    evarobot = [PYTHON, '-m', 'evarobot_lowlevel']
    proc = subprocess.run([*evarobot, 'sim', '--duration', '45', '--payload', '2', '--payload-change', '25:8',
                           '--json'], capture_output=True, text=True, env=cli_env, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out['payload_true_kg'] == 8.0
    assert out['changes_detected'] == 1 and out['false_changes'] == 0
    assert out['payload_max_abs_err_settled_kg'] <= 0.5
    assert 0.0 <= out['payload_coverage'] <= 1.0
    for bad, needle in ((['--payload-change', '5'], '--payload-change'),
                        (['--payload-change', '5:80'], '--payload-change'),
                        (['--payload-change', 'x:1'], '--payload-change')):
        proc = subprocess.run([*evarobot, 'sim', '--duration', '1', *bad], capture_output=True, text=True,
                              env=cli_env, timeout=120, cwd=ROOT)
        assert proc.returncode == 2, proc.stderr
        assert needle in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_early_prior_fades_as_its_formula() -> None:
    """Kernel against the readable formulation: Lambda after n blocks = lambda + gamma^n lambda_early."""
    sc = Scenario()
    from evarobot_lowlevel.estimation.estimator import EstimatorState

    st = EstimatorState(sc.estimator, sc.estimator_model())
    rc, es = st.rc, st.eq_w
    base, early = rc[rl.RC_EQ_W + 3 : rl.RC_EQ_W + 6], rc[rl.RC_EARLY_W : rl.RC_EARLY_W + 3]
    assert early[1] == 0.0 and early[2] == pytest.approx(50.0 * base[2])  # J_eff and friction, not c_j
    assert es[rl.ES_LAM : rl.ES_LAM + 3] == pytest.approx(base + early)
    for _ in range(250):
        rs.fade_early_prior(es, rc, rl.RC_EQ_W)
    gamma = np.exp(-sc.estimator.block_s / sc.estimator.early_prior_s)
    assert rc[rl.RC_EARLY_GAMMA] == pytest.approx(gamma)
    assert es[rl.ES_LAM : rl.ES_LAM + 3] == pytest.approx(base + gamma**250 * early, rel=1e-12)
    assert np.all(st.eq_v[rl.ES_LAM : rl.ES_LAM + 3] == rc[rl.RC_EQ_V + 3 : rl.RC_EQ_V + 6])  # v-equation: none


@pytest.mark.parametrize('early_blocks', [50.0, 0.0])
def test_early_prior_keeps_j_eff_and_m_d_sane_in_the_first_seconds(early_blocks: float) -> None:
    """45 s eight, 10 kg at 0.1 m: without the early prior J_t fell to 0.01-0.3 of the truth at 2-4 s and
    m d to about half of it, which the adaptive feedforward then used; with it J_t stays near the nominal
    robot's (0.74 of the truth) and m d comes within 25 % by 3 s."""
    seeds = (7, 71)
    scs = [Scenario().with_overrides({'payload.mass_kg': 10.0, 'payload.com_x_m': -0.1, 'trajectory.period_s': 45.0,
                                      'sim.duration_s': 4.0, 'disturbance.seed': s,
                                      'estimator.robust.early_prior_blocks': early_blocks}) for s in seeds]
    batch = simulate_batch(scs)
    for sc, est in zip(scs, batch.estimates):
        truth = sc.plant().mass_properties()
        j = est.inertia_kg_m2[(est.time_s >= 2.0) & (est.time_s <= 4.0)] / truth.inertia_p_kg_m2
        late = (est.time_s >= 3.0) & (est.time_s <= 4.0)
        md = est.mass_kg[late] * est.d_m[late] / (truth.mass_kg * -truth.com_x_m)
        if early_blocks > 0.0:
            assert np.min(j) > 0.5 and np.min(md) > 0.75 and np.max(md) < 1.25, (np.min(j), np.min(md), np.max(md))
        else:  # the test can fail: the old behaviour
            assert np.min(j) < 0.3 and np.min(md) < 0.6, (np.min(j), np.min(md))
