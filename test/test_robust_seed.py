"""A change candidate's seed (the recent window at its alarm) fades out of the sums (robust_sums.fade_seed).

The kernel against its formula, in the candidate's sums and in the estimate's after a commit; and a
change during an acceleration, where the seed's pre-change part biased the new estimate for seconds.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation.estimator import EstimatorState
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import sums as rs
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.summary import truth_at


def _state(fade_s: float) -> tuple[np.ndarray, np.ndarray]:
    sc = Scenario().with_overrides({'estimator.robust.change.seed_fade_s': fade_s})
    st = EstimatorState(sc.estimator, sc.estimator_model())
    return st.rc, st.eq_v.copy()


def _slots(es: np.ndarray, p: int, y: int, zz: int, nw: int) -> np.ndarray:
    return np.concatenate([es[p : p + 9], es[y : y + 3], es[zz : zz + 9], [es[nw]]])


@pytest.mark.parametrize('where', ['candidate', 'estimate'])
def test_seed_fades_out_as_its_formula(where: str) -> None:
    """n blocks without data: sums = gamma^n (S0 - seed) + gamma^n f^n seed (estimate), f^n in the candidate."""
    rc, es = _state(2.0)
    f = rc[rl.RC_SEED_FADE]
    assert f == pytest.approx(np.exp(-rc[rl.RC_BLOCK_S] / 2.0))
    rng = np.random.default_rng(1)
    seed = rng.uniform(0.5, 2.0, 22)
    es[rl.ES_SSZP : rl.ES_SSZP + 22] = seed
    if where == 'candidate':
        slots, gamma = (rl.ES_CSZP, rl.ES_CSZY, rl.ES_CSZZ, rl.ES_CNW), 1.0
        es[rl.ES_SEED_IN] = rl.SEED_IN_CANDIDATE
    else:
        slots, gamma = (rl.ES_SZP, rl.ES_SZY, rl.ES_SZZ, rl.ES_NW), rc[rl.RC_GAMMA]
        es[rl.ES_SEED_IN] = rl.SEED_IN_ESTIMATE
    p, y, zz, nw = slots
    base = rng.uniform(5.0, 10.0, 22)  # the candidate's own data, beside the seed
    start = base + seed
    es[p : p + 9], es[y : y + 3], es[zz : zz + 9], es[nw] = start[:9], start[9:12], start[12:21], start[21]
    n = 150
    decay = np.concatenate([np.full(12, gamma), np.full(9, gamma * gamma), [gamma]])
    for _ in range(n):
        es[p : p + 9] *= gamma  # what _equation_block does to the estimate's sums (the candidate's: nothing)
        es[y : y + 3] *= gamma
        es[zz : zz + 9] *= gamma * gamma
        es[nw] *= gamma
        rs.fade_seed(es, rc, gamma)
    expected = decay**n * (base + f**n * seed)
    assert _slots(es, *slots) == pytest.approx(expected, rel=1e-9)
    assert es[rl.ES_SSZP : rl.ES_SSZP + 22] == pytest.approx(decay**n * f**n * seed, rel=1e-9)
    assert es[rl.ES_SEED_IN] != rl.SEED_IN_NONE
    for _ in range(3000):  # 60 s: the seed is gone, and the slot says so
        rs.fade_seed(es, rc, gamma)
    assert es[rl.ES_SEED_IN] == rl.SEED_IN_NONE


def test_seed_kept_when_the_fade_is_off() -> None:
    rc, es = _state(0.0)
    assert rc[rl.RC_SEED_FADE] == 1.0
    es[rl.ES_SSZP : rl.ES_SSZP + 22] = 1.0
    es[rl.ES_CSZP : rl.ES_CSZP + 22] = 3.0
    es[rl.ES_SEED_IN] = rl.SEED_IN_CANDIDATE
    before = es.copy()
    rs.fade_seed(es, rc, rc[rl.RC_GAMMA])
    assert np.array_equal(es, before)


def error_10_s_after(overrides: dict, seeds: range) -> np.ndarray:
    """Worst payload error from 10 s after a 2 -> 8 kg change at 25 s, one per seed."""
    # The eight accelerates hard just before the change (the seed's pre-change part says 2 kg).
    scenarios = [Scenario().with_overrides({'payload.mass_kg': 2.0, 'payload.changes': '25:8', 'sim.duration_s': 45.0,
                                            **overrides, 'disturbance.seed': s})
                 for s in seeds]
    batch = simulate_batch(scenarios)
    worst = []
    for est, truth in zip(batch.estimates, batch.true_inertia):
        err = np.abs(est.payload_kg - truth_at(truth, est.time_s))
        worst.append(err[est.time_s >= 35.0].max())
    return np.array(worst)


def test_a_fading_seed_leaves_no_lasting_bias_after_a_change_in_an_acceleration() -> None:
    seeds = range(7100, 7112)
    seeded = {'estimator.robust.change.relocate_s': 0.0}  # the candidate starts from the seed, not the change time
    kept = error_10_s_after({**seeded, 'estimator.robust.change.seed_fade_s': 0.0}, seeds)
    faded = error_10_s_after(seeded, seeds)  # the default fade, 2 s
    assert np.median(kept) > 0.5  # the bias this removes (0.6-1.3 kg measured)
    assert np.median(faded) <= 0.5 * np.median(kept), (np.median(faded), np.median(kept))
    assert np.all(np.isfinite(faded))


def test_a_new_alarm_takes_the_last_seed_out_of_the_estimate_first() -> None:
    """An alarm while the last change's seed still fades in the estimate: that rest leaves the sums at once."""
    from evarobot_lowlevel.estimation.robust.change import _start_candidate

    rc, es = _state(2.0)
    rng = np.random.default_rng(5)
    rest = rng.uniform(0.1, 0.5, 22)
    es[rl.ES_SSZP : rl.ES_SSZP + 22] = rest
    es[rl.ES_SEED_IN] = rl.SEED_IN_ESTIMATE
    own = rng.uniform(5.0, 10.0, 22)
    slots = (rl.ES_SZP, rl.ES_SZY, rl.ES_SZZ, rl.ES_NW)
    total = own + rest
    es[rl.ES_SZP : rl.ES_SZP + 9], es[rl.ES_SZY : rl.ES_SZY + 3] = total[:9], total[9:12]
    es[rl.ES_SZZ : rl.ES_SZZ + 9], es[rl.ES_NW] = total[12:21], total[21]
    recent = rng.uniform(1.0, 2.0, 22)
    es[rl.ES_WSZP : rl.ES_WSZP + 22] = recent
    _start_candidate(es, rc, rl.RC_EQ_V, rl.ES_WSZP, rl.SEED_IN_CANDIDATE)
    assert _slots(es, *slots) == pytest.approx(own, rel=1e-12)
    assert np.array_equal(es[rl.ES_SSZP : rl.ES_SSZP + 22], recent)  # the new seed
    assert es[rl.ES_SEED_IN] == rl.SEED_IN_CANDIDATE
