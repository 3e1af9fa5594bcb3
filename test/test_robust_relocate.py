"""The change time (robust_relocate): a change alarm's candidate starts from the data since the change.

The ring holds the sums since the start; the window since an entry is their difference, as summed in
numpy. On a step in c_m the most likely change time is found to within one entry, and the change
test's candidate then starts from exactly the data since it, with no seed to fade; with
`change_relocate_s` 0 it starts from the seed as before. Over seeds, 3 and 6 kg changes come within
±0.5 kg sooner than from the seed.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_robust_drift import EQS, _rc, _row
from test_robust_seed import error_10_s_after

from evarobot_lowlevel.estimation.robust import estimator as rb
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import relocate as rr
from evarobot_lowlevel.estimation.robust import window as rw
from evarobot_lowlevel.estimation.robust.change import change_test
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.summary import truth_at

S = rl.SUMS_SIZE
MIN_GAIN = 4  # runs of 40 (+3/-3/+6/-6 kg); measured on seed sets 7300/7400/7500/7600: +8/+13/+8/+7


def _feed(es: np.ndarray, rng: np.random.Generator, theta: np.ndarray, n_blocks: int) -> tuple[np.ndarray, ...]:
    """Add n_blocks blocks at theta to the sums since the start and the ring; returns y, p, z."""
    z = rng.normal(size=(n_blocks, 3)) * np.array([1.0, 0.3, 0.5])
    p = z + 0.2 * rng.normal(size=(n_blocks, 3))
    y = p @ theta + 0.05 * rng.normal(size=n_blocks)
    for n in range(n_blocks):
        rw.add_block_sums(es, y[n], (p[n, 0], p[n, 1], p[n, 2]), (z[n, 0], z[n, 1], z[n, 2]))
        rr.push_ring(es)
    return y, p, z


@pytest.mark.parametrize('eq', EQS)
def test_the_window_since_an_entry_is_the_blocks_since_it(eq: int) -> None:
    rc = _rc()
    rng = np.random.default_rng(31 + eq)
    es = _row(rng, rc, eq, 0.0)
    n_blocks = rl.N_RING * rl.RING_BLOCKS + 13
    y, p, z = _feed(es, rng, es[rl.ES_THETA : rl.ES_THETA + 3].copy(), n_blocks)
    assert es[rl.ES_RING_COUNT] == rl.N_RING
    out = np.empty(S)
    for k in (0, 1, 17, rl.N_RING - 1):
        age = int(rr.entry_age_blocks(es, k))
        assert age == n_blocks % rl.RING_BLOCKS + rl.RING_BLOCKS * k
        rr._since(es, k, out)
        first = n_blocks - age
        zp = np.einsum('ni,nj->ij', z[first:], p[first:]).ravel()
        zz = np.einsum('ni,nj->ij', z[first:], z[first:]).ravel()
        np.testing.assert_allclose(out, [*zp, *(z[first:].T @ y[first:]), *zz, age], rtol=1e-9, atol=1e-9)
    rr.clear_ring(es)  # a change: no entry is a change time of the next one
    assert rr.change_time(es, rc) == -1


def _stepped(rc: np.ndarray, age_blocks: int, shift: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows whose last `age_blocks` blocks are at theta (1 + shift) (the v-equation), the blocks before at theta."""
    rows = []
    for eq in EQS:
        rng = np.random.default_rng(seed + eq)
        es = _row(rng, rc, eq, 0.0)
        theta = es[rl.ES_THETA : rl.ES_THETA + 3].copy()
        _feed(es, rng, theta, rl.N_RING * rl.RING_BLOCKS - age_blocks)
        after = theta.copy()
        if eq == rl.RC_EQ_V:  # a payload change: c_v, c_d and c_m all scale with 1 / m_eff
            after *= 1.0 + shift
        _feed(es, rng, after, age_blocks)
        rows.append(es)
    return rows[0], rows[1]


def _argmax_rc() -> np.ndarray:
    rc = _rc()
    rc[rl.RC_RELOCATE_MARGIN] = 0.0
    return rc


def test_the_change_time_is_found_to_within_one_entry() -> None:
    rc = _argmax_rc()
    for age, seed in ((40, 1), (100, 2), (173, 3), (250, 4)):
        esv, _ = _stepped(rc, age, 0.3, seed)
        k = rr.change_time(esv, rc)
        assert abs(rr.entry_age_blocks(esv, k) - age) <= rl.RING_BLOCKS, (age, k)
    esv, _ = _stepped(rc, 100, 0.15, 5)
    esv[rl.ES_RING_COUNT] = 5  # the change is older than the entries (ages 0-20 blocks): the oldest of them
    assert rr.change_time(esv, rc) == 4
    short = rc.copy()
    short[rl.RC_RELOCATE_SLOTS] = 2  # only entries younger than the shortest window searched
    esv[rl.ES_RING_COUNT] = rl.N_RING
    assert rr.entry_age_blocks(esv, 1) < rr.RELOCATE_MIN_BLOCKS
    assert rr.change_time(esv, short) == -1


def test_the_change_time_is_the_latest_within_the_margin() -> None:
    rc = _argmax_rc()
    esv, _ = _stepped(rc, 200, 0.15, 6)
    k_max = rr.change_time(esv, rc)
    z2 = np.full(rl.N_RING, -1.0)
    sums = np.empty(S)
    cov = rb.covariance(esv[None, :], rc, rl.RC_EQ_V, published=False)[0]  # the tests' noise statistics
    for k in range(rl.N_RING):
        if rr.entry_age_blocks(esv, k) >= rr.RELOCATE_MIN_BLOCKS:
            rr._since(esv, k, sums)
            z2[k] = rw.c_m_z2(esv, rc, rl.RC_EQ_V, sums, esv[rl.ES_THETA : rl.ES_THETA + 3], cov,
                              np.empty(rw.WINDOW_WORK))
    assert k_max == int(np.argmax(z2)) and z2[k_max] > 100.0
    for margin in (2.0, 0.2 * z2[k_max]):
        rc[rl.RC_RELOCATE_MARGIN] = margin
        k = rr.change_time(esv, rc)
        assert k == int(np.nonzero(z2 >= z2[k_max] - margin)[0][0]) and k <= k_max
    rc[rl.RC_RELOCATE_MARGIN] = 1e12  # every entry is within it: the youngest searched
    assert rr.entry_age_blocks(esv, rr.change_time(esv, rc)) == rr.RELOCATE_MIN_BLOCKS


def _alarm(rc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A change alarm on stepped rows: change_test with the score statistic over its threshold."""
    esv, esw = _stepped(rc, 100, 0.15, 7)
    for es in (esv, esw):
        es[rl.ES_WSZP : rl.ES_WSZP + S] = np.random.default_rng(8).uniform(1.0, 2.0, S)  # the seed
    bs = np.zeros(rl.BS_SIZE)
    for _ in range(rl.CD_PERSIST_BLOCKS):
        change_test(bs, esv, esw, rc, 2.0 * rc[rl.RC_CD_THR])
    assert bs[rl.BS_CAND] == 1.0
    return bs, esv, esw


def test_a_change_alarm_s_candidate_starts_from_the_data_since_the_change_time() -> None:
    rc = _argmax_rc()
    _, esv, esw = _alarm(rc)
    k = rr.change_time(esv, rc)
    assert abs(rr.entry_age_blocks(esv, k) - 100) <= rl.RING_BLOCKS
    since = np.empty(S)
    for es in (esv, esw):
        rr._since(es, k, since)
        np.testing.assert_array_equal(es[rl.ES_CSZP : rl.ES_CSZP + S], since)
        assert es[rl.ES_SEED_IN] == rl.SEED_IN_NONE  # all the candidate's own data: nothing fades
        assert not es[rl.ES_SSZP : rl.ES_SSZP + S].any()
    off = rc.copy()
    off[rl.RC_RELOCATE_SLOTS] = 0.0  # change_relocate_s 0: the seed, as before
    _, esv, _ = _alarm(off)
    np.testing.assert_array_equal(esv[rl.ES_CSZP : rl.ES_CSZP + S], esv[rl.ES_WSZP : rl.ES_WSZP + S])
    assert esv[rl.ES_SEED_IN] == rl.SEED_IN_CANDIDATE


def test_the_search_spans_change_relocate_s() -> None:
    for seconds, slots in ((6.0, rl.N_RING), (2.0, 20), (0.0, 0), (50.0, rl.N_RING)):
        assert _rc({'estimator.robust.change.relocate_s': seconds})[rl.RC_RELOCATE_SLOTS] == slots


def test_no_candidate_is_the_output_before_it_holds_enough_data() -> None:
    rc = _argmax_rc()
    rc[rl.RC_ACCEPT] = 0.0  # the Wald decision always passes: only the data limit can hold it back
    rc[rl.RC_COMMIT], rc[rl.RC_COMMIT_BLOCKS] = 1e12, 1e9  # and it is never committed
    for extra, used in ((0.0, True), (1.0, False)):
        bs, esv, esw = _alarm(rc)
        rc_here = rc.copy()
        rc_here[rl.RC_CAND_MIN_BLOCKS] = esv[rl.ES_CNW] + extra
        use = []
        for _ in range(3 * int(rc[rl.RC_ACCEPT_BLOCKS])):
            change_test(bs, esv, esw, rc_here, 0.0)
            use.append(bs[rl.BS_USE])
        assert (max(use) == 1.0) == used
        if used:
            assert use.index(1.0) == rc[rl.RC_ACCEPT_BLOCKS] - 1
    assert _rc()[rl.RC_CAND_MIN_BLOCKS] == round(rr.CANDIDATE_MIN_S / _rc()[rl.RC_BLOCK_S])


def _within_5_s(relocate_s: float, seeds: range) -> int:
    """Runs (of 60 s; +3, -3, +6, -6 kg in turn at 20-35 s) within ±0.5 kg from 5 s after the change."""
    steps = (3.0, -3.0, 6.0, -6.0)
    runs = []
    for i, s in enumerate(seeds):
        step = steps[i % 4]
        mass = 2.0 + (i % 3) if step > 0 else 8.0 - (i % 3)
        runs.append((20.0 + 5.0 * ((i // 4) % 4), mass, step, s))
    scenarios = [Scenario().with_overrides({'payload.mass_kg': m, 'payload.changes': f'{at}:{m + step}',
                                            'estimator.robust.change.relocate_s': relocate_s, 'disturbance.seed': s})
                 for at, m, step, s in runs]
    batch = simulate_batch(scenarios)
    ok = 0
    for (at, _, _, _), est, truth in zip(runs, batch.estimates, batch.true_inertia):
        err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
        ok += bool(err[est.time_s >= at + 5.0].max() <= 0.5)
    return ok


def test_three_and_six_kg_changes_come_within_half_a_kg_sooner_from_the_change_time() -> None:
    seeds = range(7300, 7340)
    seeded, located = _within_5_s(0.0, seeds), _within_5_s(Scenario().estimator.change_relocate_s, seeds)
    assert located >= seeded + MIN_GAIN, (located, seeded)


def test_a_change_in_an_acceleration_leaves_no_lasting_bias() -> None:
    # Where the kept seed left 0.6-1.3 kg (test_robust_seed), the data since the change time leave none.
    worst = error_10_s_after({}, range(7100, 7112))
    assert np.median(worst) <= 0.3 and worst.max() <= 0.5, worst
