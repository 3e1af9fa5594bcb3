"""Change time of the robust estimator: where a change alarm's candidate starts (see `change`).

The change test raises its alarm some time after a change (0.3-4 s for 3-6 kg). A candidate seeded with
the data of about `change_seed_s` before the alarm holds part of the old payload and little of the new,
so that seed must fade out again, and 5 s after the change the candidate knows 2-3 s of data. Instead,
the alarm looks back for the most likely change time and starts the candidate from all the data since
then, which are all the new payload's:

    z^2(t) = (c_m(data since t) - c_m,est)^2 / (P(t) + P_est)   for each ring entry t

with c_m from the v-equation's data since t in the GMM form, the current estimate's friction ratio and
c_d carried (`window.c_m_z2`), against the current estimate. For a step in c_m this is the
change-point likelihood ratio: an earlier t dilutes the step with old data, a later one throws new data
away. Where the data before the change barely excite c_m, z^2 is flat before its peak and the argmax can
fall seconds early, so the change time is the latest entry within RELOCATE_MARGIN of the largest z^2.
The state keeps the sums since the start every RING_BLOCKS blocks, the last N_RING of them; the window
since t is their difference. Entries younger than RELOCATE_MIN_BLOCKS are not searched.

A window chosen for its deviation is the most deviant of many: on a rough floor (a 200 ms hold) one
1.1 s window was the output 0.2 s after its alarm, 5 kg off. So no candidate is the output before it
holds CANDIDATE_MIN_S of data (`change.change_test`).
"""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.estimation.robust.gmm import GMM_WORK
from evarobot_lowlevel.estimation.robust.layout import (EQ_PRIOR_VAR, EQ_THETA0, ES_RING_BLOCKS, ES_RING_COUNT,
                                                        ES_RING_NEW, ES_SUMS_RING, ES_THETA, ES_TSZP, ES_WIN, N_RING,
                                                        RC_EQ_V, RC_GAMMA, RC_RELOCATE_MARGIN, RC_RELOCATE_SLOTS,
                                                        RING_BLOCKS, SUMS_SIZE)
from evarobot_lowlevel.estimation.robust.noise import noise_span_since
from evarobot_lowlevel.estimation.robust.sums import estimate_covariance
from evarobot_lowlevel.estimation.robust.window import WINDOW_WORK, c_m_z2, ring_advance, ring_clear

RELOCATE_MIN_BLOCKS = 15  # the shortest window searched (0.3 s at 20 ms blocks)
RELOCATE_MARGIN = 2.0  # the change time: the latest entry whose z^2 is within this of the largest
CANDIDATE_MIN_S = 2.0  # a candidate is the output only once it holds this much data (RC_CAND_MIN_BLOCKS)


@kernel
def push_ring(es: np.ndarray) -> None:
    """Every RING_BLOCKS blocks: store the sums since the start in the ring."""
    slot = ring_advance(es, ES_RING_BLOCKS, ES_RING_NEW, ES_RING_COUNT, RING_BLOCKS, N_RING)
    if slot >= 0:
        base = ES_SUMS_RING + slot * SUMS_SIZE
        for i in range(SUMS_SIZE):
            es[base + i] = es[ES_TSZP + i]


@kernel
def clear_ring(es: np.ndarray) -> None:
    """A change: the data before it are no change time of the next one."""
    ring_clear(es, ES_RING_BLOCKS, ES_RING_COUNT)


@kernel
def _since(es: np.ndarray, k: int, out: np.ndarray) -> None:
    """out = the sums since the k-th newest ring entry (k = 0: the newest)."""
    base = ES_SUMS_RING + ((int(es[ES_RING_NEW]) - k) % N_RING) * SUMS_SIZE
    for i in range(SUMS_SIZE):
        out[i] = es[ES_TSZP + i] - es[base + i]


@kernel
def entry_age_blocks(es: np.ndarray, k: int) -> float:
    """Blocks since the k-th newest ring entry."""
    return es[ES_RING_BLOCKS] + k * RING_BLOCKS


@kernel
def change_time(esv: np.ndarray, rc: np.ndarray) -> int:
    """The change time: k of the latest ring entry whose z^2 is within RELOCATE_MARGIN of the largest; -1 if none."""
    n = min(int(rc[RC_RELOCATE_SLOTS]), int(esv[ES_RING_COUNT]))
    cov, sums, work = np.empty(9), np.empty(SUMS_SIZE), np.empty(WINDOW_WORK)
    if n < 1 or not estimate_covariance(esv, rc[RC_EQ_V + EQ_PRIOR_VAR : RC_EQ_V + EQ_PRIOR_VAR + 3],
                                        rc[RC_EQ_V + EQ_THETA0 : RC_EQ_V + EQ_THETA0 + 3], np.empty(9),
                                        np.empty(9), np.empty(GMM_WORK), cov, False):
        return -1
    z2 = np.full(n, -1.0)
    best = 0.0
    for k in range(n):
        if entry_age_blocks(esv, k) < RELOCATE_MIN_BLOCKS:
            continue
        _since(esv, k, sums)
        z2[k] = c_m_z2(esv, rc, RC_EQ_V, sums, esv[ES_THETA : ES_THETA + 3], cov, work)
        best = max(best, z2[k])
    if not best > 0.0:
        return -1
    for k in range(n):  # the latest change time the data hardly tell from the most likely one
        if z2[k] > 0.0 and z2[k] >= best - rc[RC_RELOCATE_MARGIN]:
            return k
    return -1


@kernel
def relocate(esv: np.ndarray, esw: np.ndarray, rc: np.ndarray) -> bool:
    """A change alarm: ES_WIN of both equations = the data since the most likely change time; False if none."""
    k = change_time(esv, rc)
    if k < 0:
        return False
    _since(esv, k, esv[ES_WIN : ES_WIN + SUMS_SIZE])
    _since(esw, k, esw[ES_WIN : ES_WIN + SUMS_SIZE])
    noise_span_since(esv, k, rc[RC_GAMMA])  # the change's misfit, taken out of the published noise at a commit
    noise_span_since(esw, k, rc[RC_GAMMA])
    return True
