"""The robust estimator's noise statistics (`estimation/robust/noise.py`) against their readable formulation.

Residual sums (sum e^2, sum e_t e_{t-k}) of each block's residual at the theta of its time; over the start,
sums of the blocks' rows as well, which at the start's end give the start's sums at the theta of then (the
published covariance's, ES_NDIFF). numpy computes both from the residuals themselves.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.estimation.robust import noise
from evarobot_lowlevel.estimation.robust import sums as rs

pytestmark = pytest.mark.timeout(300)
K = rl.NW_LAGS
ALL = 1e9  # a start longer than any test


def rows(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n blocks: regressors p (n, 3), a true theta, y = p theta + a held (strongly coloured) noise."""
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3)) * (1.0, 0.3, 2.0)
    theta = np.array([0.8, -0.2, 0.05])
    e = np.repeat(rng.standard_normal(n // 5 + 1), 5)[:n] * 0.1
    return p, theta, p @ theta + e


def feed(es: np.ndarray, p: np.ndarray, y: np.ndarray, gamma: float = 1.0, start: float = ALL) -> None:
    """Add every row with its residual at the theta in `es` (as the estimator does); a start of `start` blocks."""
    for pt, yt in zip(p, y):
        noise.add_noise_row(es, gamma, start, yt, *pt, yt - pt @ es[rl.ES_THETA : rl.ES_THETA + 3])


def residual_sums(e: np.ndarray, gamma: float = 1.0) -> np.ndarray:
    """[sum g^(n-1-t) e_t^2, sum g^(n-1-t) e_t e_{t-k} for k = 1..K] with forgetting g."""
    n = len(e)
    w = gamma ** np.arange(n - 1, -1, -1)
    out = [np.sum(w * e * e)]
    out += [np.sum(w[k:] * e[k:] * e[:-k]) for k in range(1, K + 1)]
    return np.array(out)


def stated(es: np.ndarray) -> np.ndarray:
    """The row's residual sums: [ES_SSE, ES_LAGS...]."""
    return np.concatenate([[es[rl.ES_SSE]], es[rl.ES_LAGS : rl.ES_LAGS + K]])


@pytest.mark.parametrize('gamma', [1.0, 0.995])
def test_start_sums_are_those_of_the_residuals_at_any_theta(gamma: float) -> None:
    """The start's row sums at theta equal numpy's residual sums at that theta, for the true theta and another."""
    p, theta, y = rows(1500, 3)
    es = np.zeros(rl.ES_SIZE)
    feed(es, p, y, gamma)
    out = np.empty(1 + K)
    for th in (theta, theta + (0.3, -0.1, 0.02)):
        es[rl.ES_THETA : rl.ES_THETA + 3] = th
        noise.start_sums_at_theta(es, out)
        expected = residual_sums(y - p @ th, gamma)
        assert np.allclose(out, expected, rtol=1e-9, atol=1e-9 * expected[0])


def test_long_run_factor_is_newey_west_of_the_residuals() -> None:
    """1 + 2 sum_k (1 - k/(K+1)) r_k of the residuals as they came: near the held process's 5."""
    p, theta, y = rows(1500, 4)
    es = np.zeros(rl.ES_SIZE)
    es[rl.ES_THETA : rl.ES_THETA + 3] = theta
    feed(es, p, y)
    s = residual_sums(y - p @ theta)
    assert np.allclose(stated(es), s, rtol=1e-12, atol=1e-12 * s[0])
    expected = 1.0 + 2.0 * np.sum((1.0 - np.arange(1, K + 1) / (K + 1)) * s[1:] / s[0])
    assert rs._long_run(es, False) == pytest.approx(expected, rel=1e-12)
    assert 3.0 < expected < 6.0


def published(es: np.ndarray) -> np.ndarray:
    """The published covariance's residual sums: the row's with ES_NDIFF."""
    return stated(es) + es[rl.ES_NDIFF : rl.ES_NDIFF + 1 + K]


def test_the_start_ends_at_the_theta_of_then() -> None:
    """Residuals taken while theta was wrong leave no trace in the published sums once the start ends."""
    p, theta, y = rows(1500, 5)
    es = np.zeros(rl.ES_SIZE)
    es[rl.ES_THETA : rl.ES_THETA + 3] = theta * 3.0  # the climb: far off for the first 500 blocks
    feed(es, p[:500], y[:500])
    es[rl.ES_THETA : rl.ES_THETA + 3] = theta
    feed(es, p[500:], y[500:])
    came = stated(es)
    assert came[0] > 2.0 * residual_sums(y - p @ theta)[0]  # as they came: the climb's misfit
    noise.end_noise_start(es, True)
    assert np.array_equal(stated(es), came)  # the tests' sums stay
    s = residual_sums(y - p @ theta)
    assert np.allclose(published(es), s, rtol=1e-9, atol=1e-9 * s[0])
    expected = 1.0 + 2.0 * np.sum((1.0 - np.arange(1, K + 1) / (K + 1)) * s[1:] / s[0])
    assert rs._long_run(es, True) == pytest.approx(min(max(expected, 0.5), K + 1.0), rel=1e-9)
    assert es[rl.ES_NAFTER] == 1.0


def test_the_start_ends_by_itself_after_its_blocks() -> None:
    """The first block after `start_blocks` ends it at the theta it finds; later residuals count as they come."""
    p, theta, y = rows(1000, 7)
    gamma = 0.999
    es = np.zeros(rl.ES_SIZE)
    es[rl.ES_THETA : rl.ES_THETA + 3] = theta
    feed(es, p[:600], y[:600], gamma, start=600)
    assert es[rl.ES_NAFTER] == 0.0
    thetas = [theta + (0.5 + 0.01 * i, 0.0, 0.0) for i in range(400)]  # theta moves with every block
    for th, pt, yt in zip(thetas, p[600:], y[600:]):
        es[rl.ES_THETA : rl.ES_THETA + 3] = th
        noise.add_noise_row(es, gamma, 600, yt, *pt, yt - pt @ th)
    assert es[rl.ES_NAFTER] == 1.0
    later = np.array([yt - pt @ th for th, pt, yt in zip(thetas, p[600:], y[600:])])
    own = np.concatenate([y[:600] - p[:600] @ theta, later])  # each at the theta of its time
    came = residual_sums(own, gamma)
    assert np.allclose(stated(es), came, rtol=1e-9, atol=1e-9 * came[0])
    # published: the start's own pairs at the theta of its end, the rest as they came
    at_end = residual_sums(y[:600] - p[:600] @ thetas[0], gamma)
    expected = came + (at_end - residual_sums(own[:600], gamma)) * gamma ** 400
    assert np.allclose(published(es), expected, rtol=1e-9, atol=1e-9 * expected[0])


def test_an_alarm_in_the_start_keeps_the_sums() -> None:
    """end_noise_start without theta (an alarm) publishes the sums as they came; once over, ending again is nothing."""
    p, theta, y = rows(300, 8)
    es = np.zeros(rl.ES_SIZE)
    es[rl.ES_THETA : rl.ES_THETA + 3] = theta * 2.0
    feed(es, p, y)
    before = es.copy()
    noise.end_noise_start(es, False)
    assert np.array_equal(published(es), stated(before)) and es[rl.ES_NAFTER] == 1.0
    after = es.copy()
    noise.end_noise_start(es, True)
    assert np.array_equal(es, after)


def test_a_row_beyond_the_clip_counts_at_its_size() -> None:
    """With sigma known, a residual of 10 sigma counts as CLIP_SIGMAS sigma, as it came and in the start's rows."""
    p, theta, y = rows(200, 6)
    es = np.zeros(rl.ES_SIZE)
    es[rl.ES_THETA : rl.ES_THETA + 3] = theta
    feed(es, p, y)
    out = np.empty(1 + K)
    noise.start_sums_at_theta(es, out)
    before, rows_before = es[rl.ES_SSE], out[0]
    es[rl.ES_SIGMA2] = 0.01
    noise.add_noise_row(es, 1.0, ALL, p[0] @ theta + 1.0, *p[0], 1.0)  # residual 1.0 = 10 sigma
    noise.start_sums_at_theta(es, out)
    assert es[rl.ES_SSE] - before == pytest.approx((rl.CLIP_SIGMAS * 0.1) ** 2, rel=1e-9)
    assert out[0] - rows_before == pytest.approx((rl.CLIP_SIGMAS * 0.1) ** 2, rel=1e-9)


def test_a_heavy_payload_is_stated_as_precise_as_a_light_one() -> None:
    """The published payload std at 20 s does not carry the start's climb from 0 kg (robust.noise_start_s).

    The oracle's spread does not depend on the payload; over these 16 seeds, with every residual as it came
    the median std of a 10 kg payload is 1.22 times a 1 kg one's (the climb's misfit); with the start's at
    its end, 1.01.
    """
    from evarobot_lowlevel.sim.batch import simulate_batch
    from evarobot_lowlevel.sim.params import Scenario

    def median_std(kg: float, extra: dict) -> float:
        scenarios = [Scenario().with_overrides({'payload.mass_kg': kg, 'disturbance.seed': 9000 + i,
                                                'sim.duration_s': 21.0, **extra}) for i in range(16)]
        batch = simulate_batch(scenarios)
        k = int(np.argmin(np.abs(batch.estimates[0].time_s - 20.0)))
        return float(np.median([est.mass_std_kg[k] for est in batch.estimates]))

    assert median_std(10.0, {}) / median_std(1.0, {}) < 1.1
    came = {'estimator.robust.noise_start_s': 0.0}  # every residual as it came: the climb counts
    assert median_std(10.0, came) / median_std(1.0, came) > 1.1


def uniform_rows(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n blocks whose residuals at the true theta (set in the row) never reach the clip: uniform, held 5 blocks."""
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3))
    e = np.repeat(rng.uniform(-0.1, 0.1, n // 5 + 1), 5)[:n]
    return p, e


def fed_with_ring(p: np.ndarray, e: np.ndarray, gamma: float) -> np.ndarray:
    """A row fed as `estimator._equation_block` does: `relocate`'s ring, the noise row, the noise ring entry."""
    from evarobot_lowlevel.estimation.robust.relocate import push_ring

    es = np.zeros(rl.ES_SIZE)
    es[rl.ES_THETA : rl.ES_THETA + 3] = (0.8, -0.2, 0.05)
    for pt, et in zip(p, e):
        push_ring(es)
        noise.add_noise_row(es, gamma, 50.0, pt @ es[rl.ES_THETA : rl.ES_THETA + 3] + et, *pt, et)
        noise.push_noise_ring(es)
    return es


def weighted_sums(e: np.ndarray, gamma: float, rows: slice) -> np.ndarray:
    """[weight, sum e_t^2, sum e_t e_{t-k}] over the rows t in `rows` (forgetting from the last row of `e`)."""
    n = len(e)
    t = np.arange(n)[rows]
    w = gamma ** (n - 1 - t)
    out = [np.sum(w), np.sum(w * e[t] ** 2)]
    out += [np.sum(w[t >= k] * e[t[t >= k]] * e[t[t >= k] - k]) for k in range(1, K + 1)]
    return np.array(out)


def published_weighted(es: np.ndarray) -> np.ndarray:
    """The published noise statistics' [weight, sum e^2, lag sums]."""
    return np.concatenate([[es[rl.ES_NNW] + es[rl.ES_NDIFF_W]], stated(es) + es[rl.ES_NDIFF : rl.ES_NDIFF + 1 + K]])


@pytest.mark.parametrize('k', [0, 3, 17])
def test_the_span_since_a_ring_entry_is_that_of_its_rows(k: int) -> None:
    """`noise_span_since`: the weight and residual sums of the rows after the k-th newest entry (lags across it too)."""
    gamma, n = 0.995, 1003
    p, e = uniform_rows(n, 11)
    es = fed_with_ring(p, e, gamma)
    noise.noise_span_since(es, k, gamma)
    first = n - n % rl.RING_BLOCKS - rl.RING_BLOCKS * k  # the newest entry holds the rows up to block 1000
    span = es[rl.ES_NSPAN : rl.ES_NSPAN + rl.NC_SIZE]
    assert span[rl.NC_BLOCKS] == 1.0
    assert span[rl.NC_NNW:] == pytest.approx(weighted_sums(e, gamma, slice(first, None)), rel=1e-9, abs=1e-12)


def test_a_commit_takes_the_span_out_and_rescales_by_the_torque_gain() -> None:
    """`commit_noise`: the published sums are (g_new / g_old)^2 those of the rows before the span; a drop keeps them."""
    gamma, n, k = 0.995, 1003, 12
    p, e = uniform_rows(n, 12)
    es = fed_with_ring(p, e, gamma)
    first = n - n % rl.RING_BLOCKS - rl.RING_BLOCKS * k
    noise.noise_span_since(es, k, gamma)
    dropped = es.copy()
    noise.drop_noise_span(dropped)
    noise.commit_noise(dropped)  # no span any more, and the gain did not change: nothing moves
    assert published_weighted(dropped) == pytest.approx(published_weighted(es), rel=1e-12)
    es[rl.ES_OTHETA + 2] = 0.05
    es[rl.ES_THETA + 2] = 0.025  # the torque's gain halved: a payload about twice the mass
    noise.commit_noise(es)
    before = weighted_sums(e, gamma, slice(0, first))
    assert published_weighted(es)[0] == pytest.approx(before[0], rel=1e-9)
    assert published_weighted(es)[1:] == pytest.approx(0.25 * before[1:], rel=1e-9, abs=1e-12)
    assert es[rl.ES_NSPAN + rl.NC_BLOCKS] == 0.0


def test_after_a_change_a_heavier_payload_is_stated_as_precise_as_a_lighter_one() -> None:
    """10-15 s after a 6 kg change the published std is the same up (2 -> 8 kg) as down (8 -> 2 kg).

    The oracle's spread does not depend on the payload or the direction. Over these 12 seeds the median std
    up is 0.99 times down's; with the change's misfit until its alarm in the noise statistics, and the old
    payload's noise level, 1.53 (the misfit's colour inflates both, and the lighter old payload's noise
    the heavier new one's).
    """
    from evarobot_lowlevel.sim.batch import simulate_batch
    from evarobot_lowlevel.sim.params import Scenario

    def median_std(before_kg: float, after_kg: float) -> float:
        scenarios = [Scenario().with_overrides({'payload.mass_kg': before_kg, 'payload.changes': f'20:{after_kg}',
                                                'disturbance.seed': 9000 + i, 'sim.duration_s': 36.0})
                     for i in range(12)]
        batch = simulate_batch(scenarios)
        t = batch.estimates[0].time_s
        assert all(est.changes[-1] == 1 for est in batch.estimates)
        return float(np.median([est.mass_std_kg[(t >= 30.0) & (t <= 35.0)] for est in batch.estimates]))

    assert 0.8 < median_std(2.0, 8.0) / median_std(8.0, 2.0) < 1.25


def test_the_published_statistics_never_move_the_estimate() -> None:
    """The start's and a commit's published noise statistics, and the drift check, change intervals only.

    The same runs (changes committed and none) with the start's residuals as they came and a drift
    threshold out of reach give the same estimates and detections to the last bit, and other intervals.
    """
    from evarobot_lowlevel.sim.batch import simulate_batch
    from evarobot_lowlevel.sim.params import Scenario

    cases = [({'payload.mass_kg': 2.0, 'payload.changes': '20:8'}, 9100), ({'payload.mass_kg': 7.0,
              'payload.changes': '25:4'}, 9101), ({'payload.mass_kg': 10.0}, 9102)]

    def run(extra: dict):
        return simulate_batch([Scenario().with_overrides({**case, 'disturbance.seed': seed, 'sim.duration_s': 40.0,
                                                          **extra}) for case, seed in cases]).estimates

    default = run({})
    other = run({'estimator.robust.noise_start_s': 0.0, 'estimator.robust.drift.threshold': 1e5})
    assert [int(est.changes[-1]) for est in default] == [1, 1, 0]
    for a, b in zip(default, other):
        assert np.array_equal(a.payload_kg, b.payload_kg) and np.array_equal(a.changes, b.changes)
        assert np.array_equal(a.inertia_kg_m2, b.inertia_kg_m2)
        assert not np.allclose(a.mass_std_kg, b.mass_std_kg, rtol=1e-3)
