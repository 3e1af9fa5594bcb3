"""The drift alarm (robust_window, robust_change.change_test): a change too small for the change test.

The window is the blocks since the oldest checkpoint, its statistic is the z^2 of c_m against the
estimate at that checkpoint and behaves as a chi-square(1) on steady runs, the alarm waits while the
change test sees something, its candidate is decided on the same z^2 (not on the change test's Wald
statistic), and over seeds it brings the estimate to ±1 kg changes where the forgetting alone does not.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_robust_drift import EQS, _rc, _row

from evarobot_lowlevel.estimation.robust import estimator as rb
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import sums as rs
from evarobot_lowlevel.estimation.robust import window as rw
from evarobot_lowlevel.estimation.robust.change import change_test
from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK, carried_information, gmm_solve
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper
from evarobot_lowlevel.sim.summary import payload_figures, truth_at

S = rl.SUMS_SIZE


@pytest.mark.parametrize('eq', EQS)
def test_the_window_is_the_blocks_since_its_oldest_checkpoint(eq: int) -> None:
    rc = _rc()
    rng = np.random.default_rng(21 + eq)
    es = _row(rng, rc, eq, 0.0)
    n_blocks = rl.N_CP * rl.CP_BLOCKS + 37
    y, p, z = rng.normal(size=n_blocks), rng.normal(size=(n_blocks, 3)), rng.normal(size=(n_blocks, 3))
    thetas = []
    for n in range(n_blocks):
        rw.add_block_sums(es, y[n], (p[n, 0], p[n, 1], p[n, 2]), (z[n, 0], z[n, 1], z[n, 2]))
        rw.push_checkpoint(es, rc, eq)
        thetas.append(es[rl.ES_THETA : rl.ES_THETA + 3].copy())
        es[rl.ES_THETA : rl.ES_THETA + 3] *= 1.0 + 1e-3 * rng.normal(size=3)  # each checkpoint its own estimate
        if n < rl.N_CP * rl.CP_BLOCKS - 1:
            assert rw.window_sums(es) == -1  # not N_CP checkpoints yet
    base = rw.window_sums(es)
    assert base >= 0
    first = rl.CP_BLOCKS  # the oldest checkpoint kept was taken after block CP_BLOCKS - 1
    zp = np.einsum('ni,nj->ij', z[first:], p[first:]).ravel()
    zy = z[first:].T @ y[first:]
    zz = np.einsum('ni,nj->ij', z[first:], z[first:]).ravel()
    np.testing.assert_allclose(es[rl.ES_WIN : rl.ES_WIN + S], [*zp, *zy, *zz, n_blocks - first], rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(es[base + S : base + S + 3], thetas[first - 1])
    cov = es[base + S + 3 : base + rl.CP_SIZE].reshape(3, 3)
    if eq == rl.RC_EQ_V:  # the window's reference (keep_window_reference)
        assert np.isfinite(cov).all() and (np.diag(cov) > 0.0).all()
    else:  # nothing reads the w-equation's
        assert np.isnan(cov).all()
    rw.clear_checkpoints(es)  # a change: the window starts again
    assert rw.window_sums(es) == -1


def _windowed(rc: np.ndarray, eq: int, shift: float, seed: int) -> np.ndarray:
    """A row whose window (the drift slots of `_row`) is at theta (1 + shift), its checkpoints at theta."""
    es = _row(np.random.default_rng(seed), rc, eq, shift)
    es[rl.ES_TSZP : rl.ES_TSZP + S] = es[rl.ES_DSZP : rl.ES_DSZP + S]
    cov = rb.covariance(es[None, :], rc, eq, published=False)[0]  # the tests' noise statistics
    for slot in range(rl.N_CP):
        base = rl.ES_CP + slot * rl.CP_SIZE
        es[base : base + S] = 0.0
        es[base + S : base + S + 3] = es[rl.ES_THETA : rl.ES_THETA + 3]
        es[base + S + 3 : base + rl.CP_SIZE] = cov
    es[rl.ES_CP_COUNT], es[rl.ES_CP_NEW] = rl.N_CP, rl.N_CP - 1
    return es


@pytest.mark.parametrize('eq', EQS)
def test_the_statistic_is_the_z2_of_c_m_against_the_checkpoint(eq: int) -> None:
    rc = _rc()
    for shift in (0.0, 0.01, 0.05):
        es = _windowed(rc, eq, shift, 11 + eq)
        stat = rw.window_statistic(es, rc, eq, np.empty(rw.WINDOW_WORK))
        theta_ref = es[rl.ES_THETA : rl.ES_THETA + 3].copy()
        cov_ref = rb.covariance(es[None, :], rc, eq, published=False)[0]
        omega, omth, theta, cov = np.empty(9), np.empty(3), np.empty(3), np.empty(9)
        carried_information(theta_ref, cov_ref, rc[eq + 2], rc[rl.RC_CARRY_CD] if eq == rl.RC_EQ_V else 0.0,
                            omega, omth)
        win = es[rl.ES_TSZP : rl.ES_TSZP + S]
        assert gmm_solve(win[0:9], win[9:12], win[12:21], rs.gmm_scale(es, rc, eq), rc[eq + 6 : eq + 9], theta_ref,
                         omega, omth, np.empty(GMM_WORK), theta, cov)
        assert stat == pytest.approx((theta[2] - theta_ref[2]) ** 2 / (cov[8] + cov_ref[8]), rel=1e-9)
        if shift == 0.05:
            assert stat > 50.0
    es[rl.ES_DNW] = 1.01 * 0.5 * es[rl.ES_NW]  # recent data are most of the estimate's: no check
    assert rw.window_statistic(es, rc, eq, np.empty(rw.WINDOW_WORK)) == -1.0
    es = _windowed(rc, eq, 0.0, 3)
    es[rl.ES_CP_COUNT] = rl.N_CP - 1  # a window shorter than N_CP checkpoints: no check
    assert rw.window_statistic(es, rc, eq, np.empty(rw.WINDOW_WORK)) == -1.0


def test_on_steady_runs_the_statistic_is_a_chi_square_1() -> None:
    stats = []
    for i, seed in enumerate(range(7640, 7646)):
        sc = Scenario().with_overrides({'payload.mass_kg': 1.0 + 1.5 * i, 'disturbance.seed': seed})
        run = Stepper(sc, log_steps=False)
        run.advance(run.steps + 1)
        rows = run.est_log[int(20.0 / 0.02) :]
        assert (rows[:, rl.BS_CHANGES] == 0.0).all()
        stats.append(rows[rows[:, rl.BS_DRIFT] >= 0.0, rl.BS_DRIFT])
    stat = np.concatenate(stats)
    assert len(stat) > 0.8 * 6 * 40 / 0.02  # the check runs from 20 s on
    assert 0.6 < stat.mean() < 1.6, stat.mean()  # chi-square(1): mean 1
    assert np.quantile(stat, 0.99) < Scenario().estimator.drift_alarm


def _blocks_to_alarm(rc: np.ndarray, stats: list[float], shift: float = 0.3) -> tuple[int, np.ndarray, np.ndarray,
                                                                                         np.ndarray]:
    """change_test on fixed states (the v-equation's window off its estimate) until a candidate starts."""
    esv, esw = _windowed(rc, rl.RC_EQ_V, shift, 4), _windowed(rc, rl.RC_EQ_W, 0.0, 5)
    rng = np.random.default_rng(4)
    esv[rl.ES_WSZP : rl.ES_WSZP + S] = rng.uniform(1.0, 2.0, S)  # the change alarm's recent window
    bs = np.zeros(rl.BS_SIZE)
    for n, stat in enumerate(stats, start=1):
        change_test(bs, esv, esw, rc, stat)
        if bs[rl.BS_CAND] > 0.0:
            return n, bs, esv, esw
    return -1, bs, esv, esw


def test_the_alarm_starts_a_candidate_from_the_window_after_its_hold() -> None:
    rc = _rc()
    hold = int(rc[rl.RC_DRIFT_ALARM_BLOCKS])
    assert hold == round(Scenario().estimator.drift_alarm_s / rc[rl.RC_BLOCK_S]) and hold > rl.CD_PERSIST_BLOCKS
    n, _, esv, esw = _blocks_to_alarm(rc, [0.0] * 200)
    assert n == hold
    for es in (esv, esw):
        np.testing.assert_array_equal(es[rl.ES_CSZP : rl.ES_CSZP + S], es[rl.ES_TSZP : rl.ES_TSZP + S])
        np.testing.assert_array_equal(es[rl.ES_SSZP : rl.ES_SSZP + S], es[rl.ES_TSZP : rl.ES_TSZP + S])
        assert es[rl.ES_SEED_IN] == rl.SEED_IN_CANDIDATE_KEPT
    base = rl.ES_CP  # the oldest checkpoint: its estimate is the candidate's reference
    np.testing.assert_array_equal(esv[rl.ES_WREF : rl.ES_WREF + 12], esv[base + S : base + rl.CP_SIZE])
    off = rc.copy()
    off[rl.RC_DRIFT_ALARM] = 0.0
    assert _blocks_to_alarm(off, [0.0] * 200)[0] == -1
    assert _blocks_to_alarm(rc, [0.0] * 200, shift=0.0)[0] == -1  # no drift: no alarm


def test_the_change_test_s_alarm_comes_first_and_the_drift_alarm_waits_for_it() -> None:
    rc = _rc()
    over = 2.0 * rc[rl.RC_CD_THR]
    n, _, esv, _ = _blocks_to_alarm(rc, [over] * 200)  # the change test sees a change: its own alarm
    assert n == rl.CD_PERSIST_BLOCKS
    np.testing.assert_array_equal(esv[rl.ES_CSZP : rl.ES_CSZP + S], esv[rl.ES_WSZP : rl.ES_WSZP + S])
    assert esv[rl.ES_SEED_IN] == rl.SEED_IN_CANDIDATE
    # Over the threshold for 5 blocks in every 10 (never long enough for its alarm): the drift alarm
    # counts only the other blocks, so it needs twice its hold.
    hold = int(rc[rl.RC_DRIFT_ALARM_BLOCKS])
    n, _, esv, _ = _blocks_to_alarm(rc, ([over] * 5 + [0.0] * 5) * 40)
    assert n == 2 * hold
    assert esv[rl.ES_SEED_IN] == rl.SEED_IN_CANDIDATE_KEPT


def _decide(rc: np.ndarray, blocks: int = 300) -> tuple[list[float], list[float], np.ndarray, np.ndarray]:
    """After a drift alarm on fixed states: BS_USE and BS_CHANGES per block, and the rows as they end."""
    n, bs, esv, esw = _blocks_to_alarm(rc, [0.0] * 200, shift=0.03)
    assert n > 0
    use, changes = [], []
    for _ in range(blocks):
        change_test(bs, esv, esw, rc, 0.0)
        use.append(bs[rl.BS_USE])
        changes.append(bs[rl.BS_CHANGES])
        if bs[rl.BS_CHANGES] > 0.0:
            break
    return use, changes, esv, esw


def test_a_window_candidate_is_decided_on_its_z2_not_on_the_wald_statistic() -> None:
    rc = _rc()
    accept, commit = int(rc[rl.RC_DRIFT_ACCEPT_BLOCKS]), int(rc[rl.RC_DRIFT_COMMIT_BLOCKS])
    use, changes, esv, _ = _decide(rc)
    z2 = rw.candidate_z2(esv)
    d = esv[rl.ES_CTHETA + 2] - esv[rl.ES_WREF + 2]
    assert z2 == pytest.approx(d * d / (esv[rl.ES_CCOV + 8] + esv[rl.ES_WREF + 3 + 8]), rel=1e-12)
    assert z2 > rc[rl.RC_DRIFT_ACCEPT]
    assert accept == 50 and accept != int(rc[rl.RC_ACCEPT_BLOCKS])  # drift_accept_s 1 s, not change_accept_s
    assert use.index(1.0) == accept - 1  # the output after drift_accept_s over drift_accept
    assert len(changes) == accept + commit and changes[-1] == 1.0  # replaced after drift_commit_s as the output
    no_wald = rc.copy()
    no_wald[rl.RC_ACCEPT] = no_wald[rl.RC_COMMIT] = 1e12  # the change test's decision could never pass
    assert _decide(no_wald)[1][-1] == 1.0
    strict = rc.copy()
    strict[rl.RC_DRIFT_ACCEPT] = 2.0 * z2  # its own threshold out of reach: dropped at the end of its life
    use, changes, _, _ = _decide(strict, blocks=int(rc[rl.RC_CAND_MAX]) + 5)
    assert max(use) == 0.0 and max(changes) == 0.0


def test_the_drift_seed_is_kept_in_the_candidate_and_fades_after_a_commit() -> None:
    from evarobot_lowlevel.estimation.robust.change import _discount

    rc = _rc()
    es = _row(np.random.default_rng(8), rc, rl.RC_EQ_V, 0.1)
    seed = np.random.default_rng(9).uniform(1.0, 2.0, S)
    es[rl.ES_SSZP : rl.ES_SSZP + S] = seed
    es[rl.ES_CSZP : rl.ES_CSZP + S] = seed + 1.0
    es[rl.ES_SEED_IN] = rl.SEED_IN_CANDIDATE_KEPT
    before = es.copy()
    rs.fade_seed(es, rc, 1.0)
    assert np.array_equal(es, before)
    es[rl.ES_CP_COUNT] = rl.N_CP
    _discount(es, 0.0, True)
    assert es[rl.ES_SEED_IN] == rl.SEED_IN_ESTIMATE
    assert es[rl.ES_CP_COUNT] == 0.0  # the checkpoints held the old estimate
    nw = es[rl.ES_NW]
    rs.fade_seed(es, rc, rc[rl.RC_GAMMA])
    assert es[rl.ES_NW] < nw - 0.5 * (1.0 - rc[rl.RC_SEED_FADE]) * seed[21]  # now it fades out


def _one_kg_changes(alarm: float, seeds: range) -> tuple[int, int]:
    """Runs (of 60 s, ±1 kg at 20-35 s) found after the change, and with final error <= 0.3 kg."""
    scenarios = [Scenario().with_overrides({'payload.mass_kg': 2.0 + (i % 6), 'estimator.robust.drift.alarm': alarm,
                                            'payload.changes': f'{20 + 5 * (i % 4)}:{2.0 + (i % 6) + (-1) ** i}',
                                            'disturbance.seed': s}) for i, s in enumerate(seeds)]
    batch = simulate_batch(scenarios)
    found, final = 0, 0
    for sc, est, truth in zip(scenarios, batch.estimates, batch.true_inertia):
        change_at = float(sc.payload.changes.split(':')[0])
        found += any(t > change_at for t in payload_figures(est, truth)['change_times_s'])
        final += bool(abs(est.payload_kg[-1] - truth_at(truth, est.time_s)[-1]) <= 0.3)
    return found, final


def test_the_drift_alarm_finds_one_kg_changes_the_forgetting_does_not() -> None:
    # Measured on seed sets 7600 / 7700 / 7800 / 7900 (24 runs each), found and final error <= 0.3 kg:
    # without the alarm 2 / 1 / 1 / 0 and 6 / 10 / 5 / 6, with it 16 / 19 / 16 / 18 and 18 / 19 / 18 / 22
    # (the first drift alarm, on the drift check's W: 11 / 11 / 7 / 13 and 15 / 15 / 10 / 18).
    seeds = range(7600, 7624)
    found_off, final_off = _one_kg_changes(0.0, seeds)
    found_on, final_on = _one_kg_changes(Scenario().estimator.drift_alarm, seeds)  # the default
    assert found_on >= found_off + 10, (found_on, found_off)
    assert final_on >= final_off + 7, (final_on, final_off)
