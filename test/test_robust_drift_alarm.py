"""The drift alarm (robust_change.change_test): a change too small for the change test starts a candidate.

The alarm's statistic is the drift check's, it waits while the change test sees something, the candidate
starts from the drift check's sums with a seed that fades only after a commit, and over seeds the alarm
brings the estimate to ±1 kg changes where the forgetting alone does not.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_robust_drift import EQS, _rc, _row

from evarobot_lowlevel.estimation import robust as rb
from evarobot_lowlevel.estimation.robust_change import change_test
from evarobot_lowlevel.estimation.robust_drift import DRIFT_WORK, RECENT_SHARE_MAX, drift_statistic, recent_estimate
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.summary import payload_figures, truth_at


@pytest.mark.parametrize('eq', EQS)
def test_the_alarm_reads_the_drift_check_s_statistic(eq: int) -> None:
    rc = _rc()
    rng = np.random.default_rng(11 + eq)
    for shift in (0.0, 0.01, 0.05):
        row = _row(rng, rc, eq, shift)
        theta = row[rb.ES_THETA : rb.ES_THETA + 3].copy()
        cov = rb.covariance(row, rc, eq)[0]
        wald = recent_estimate(row, rc, eq, theta, cov, np.empty(200), np.empty(3), np.empty(9))
        assert wald > 0.0
        assert drift_statistic(row, rc, eq, np.empty(DRIFT_WORK)) == pytest.approx(wald, rel=1e-12)
    row[rb.ES_DNW] = 1.01 * RECENT_SHARE_MAX * row[rb.ES_NW]  # recent data are most of it: no check
    assert drift_statistic(row, rc, eq, np.empty(DRIFT_WORK)) == -1.0


def _blocks_to_alarm(rc: np.ndarray, stats: list[float]) -> tuple[int, np.ndarray, np.ndarray]:
    """change_test on fixed states (the v-equation's recent data off its estimate) until a candidate starts."""
    rng = np.random.default_rng(4)
    esv, esw = _row(rng, rc, rb.RC_EQ_V, 0.3), _row(rng, rc, rb.RC_EQ_W, 0.0)
    esv[rb.ES_WSZP : rb.ES_WSZP + 22] = rng.uniform(1.0, 2.0, 22)  # the change alarm's recent window
    before = esv.copy()
    bs = np.zeros(rb.BS_SIZE)
    for n, stat in enumerate(stats, start=1):
        change_test(bs, esv, esw, rc, stat)
        if bs[rb.BS_CAND] > 0.0:
            return n, before, esv
    return -1, before, esv


def test_the_alarm_starts_a_candidate_from_the_drift_sums_after_its_hold() -> None:
    rc = _rc()
    hold = int(rc[rb.RC_DRIFT_ALARM_BLOCKS])
    assert hold == round(Scenario().estimator.drift_alarm_s / rc[rb.RC_BLOCK_S]) and hold > rb.CD_PERSIST_BLOCKS
    n, before, esv = _blocks_to_alarm(rc, [0.0] * 200)
    assert n == hold
    assert np.array_equal(esv[rb.ES_CSZP : rb.ES_CSZP + 22], before[rb.ES_DSZP : rb.ES_DSZP + 22])
    assert np.array_equal(esv[rb.ES_SSZP : rb.ES_SSZP + 22], before[rb.ES_DSZP : rb.ES_DSZP + 22])
    assert esv[rb.ES_SEED_IN] == rb.SEED_IN_CANDIDATE_KEPT
    off = rc.copy()
    off[rb.RC_DRIFT_ALARM] = 0.0
    assert _blocks_to_alarm(off, [0.0] * 200)[0] == -1


def test_the_change_test_s_alarm_comes_first_and_the_drift_alarm_waits_for_it() -> None:
    rc = _rc()
    over = 2.0 * rc[rb.RC_CD_THR]
    n, before, esv = _blocks_to_alarm(rc, [over] * 200)  # the change test sees a change: its own alarm
    assert n == rb.CD_PERSIST_BLOCKS
    assert np.array_equal(esv[rb.ES_CSZP : rb.ES_CSZP + 22], before[rb.ES_WSZP : rb.ES_WSZP + 22])
    assert esv[rb.ES_SEED_IN] == rb.SEED_IN_CANDIDATE
    # Over the threshold for 5 blocks in every 10 (never long enough for its alarm): the drift alarm
    # counts only the other blocks, so it needs twice its hold.
    hold = int(rc[rb.RC_DRIFT_ALARM_BLOCKS])
    n, _, esv = _blocks_to_alarm(rc, ([over] * 5 + [0.0] * 5) * 40)
    assert n == 2 * hold
    assert esv[rb.ES_SEED_IN] == rb.SEED_IN_CANDIDATE_KEPT


def test_the_drift_seed_is_kept_in_the_candidate_and_fades_after_a_commit() -> None:
    from evarobot_lowlevel.estimation.robust_change import _discount

    rc = _rc()
    es = _row(np.random.default_rng(8), rc, rb.RC_EQ_V, 0.1)
    seed = np.random.default_rng(9).uniform(1.0, 2.0, 22)
    es[rb.ES_SSZP : rb.ES_SSZP + 22] = seed
    es[rb.ES_CSZP : rb.ES_CSZP + 22] = seed + 1.0
    es[rb.ES_SEED_IN] = rb.SEED_IN_CANDIDATE_KEPT
    before = es.copy()
    rb.fade_seed(es, rc, 1.0)
    assert np.array_equal(es, before)
    _discount(es, 0.0, True)
    assert es[rb.ES_SEED_IN] == rb.SEED_IN_ESTIMATE
    nw = es[rb.ES_NW]
    rb.fade_seed(es, rc, rc[rb.RC_GAMMA])
    assert es[rb.ES_NW] < nw - 0.5 * (1.0 - rc[rb.RC_SEED_FADE]) * seed[21]  # now it fades out


def _one_kg_changes(alarm: float, seeds: range) -> tuple[int, int]:
    """Runs (of 60 s, ±1 kg at 20-35 s) found after the change, and with final error <= 0.3 kg."""
    scenarios = [Scenario().with_overrides({'payload.mass_kg': 2.0 + (i % 6), 'estimator.drift_alarm': alarm,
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
    # without the alarm 2 / 1 / 1 / 0 and 6 / 10 / 5 / 6, with it 11 / 11 / 7 / 13 and 15 / 15 / 10 / 18.
    seeds = range(7600, 7624)
    found_off, final_off = _one_kg_changes(0.0, seeds)
    found_on, final_on = _one_kg_changes(Scenario().estimator.drift_alarm, seeds)  # the default
    assert found_on >= found_off + 5, (found_on, found_off)
    assert final_on >= final_off + 4, (final_on, final_off)
