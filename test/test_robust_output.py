"""The offline feed to adaptive feedforward reads the estimator's output as estimator_node publishes it.

`sim.feed.estimate_physical` (inside the simulator's loop) and `extract.from_robust(robust.output(rows))`
(the node, bags, the sim's log) on the same state rows: the candidate while it is the output, the
estimate's interval widened by the drift check, the same payload and standard deviation.
"""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.estimation import paper
from evarobot_lowlevel.estimation.extract import from_robust
from evarobot_lowlevel.estimation.model import robust_constants
from evarobot_lowlevel.estimation.robust import estimator as rb
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.sim import feed
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper


def _rows(payload: float, change: str, seed: int) -> tuple[Scenario, np.ndarray]:
    sc = Scenario().with_overrides({'payload.mass_kg': payload, 'payload.changes': change, 'sim.duration_s': 50.0,
                                    'disturbance.seed': seed})
    run = Stepper(sc, log_steps=False)
    run.advance(run.steps + 1)
    return sc, run.est_log


def test_the_feed_gives_what_the_node_publishes_through_a_change() -> None:
    used, widened, compared = 0, 0, 0
    for payload, change, seed in ((2.0, '25:6', 31), (4.0, '20:5', 7601)):  # 2 -> 6 kg: the candidate is the output
        sc, snaps = _rows(payload, change, seed)
        model = sc.estimator_model()
        rc = robust_constants(sc.estimator, model)
        b, e = rl.BS_SIZE, rl.ES_SNAP
        bs_rows, esv_rows, esw_rows = snaps[:, :b], snaps[:, b : b + e], snaps[:, b + e : b + 2 * e]
        phys = from_robust(model, *rb.output(snaps, rc))
        plain = from_robust(model, esv_rows[:, rl.ES_THETA : rl.ES_THETA + 3], esw_rows[:, rl.ES_THETA : rl.ES_THETA + 3],
                            rb.covariance(esv_rows, rc, rl.RC_EQ_V), rb.covariance(esw_rows, rc, rl.RC_EQ_W))
        em = feed.estimate_model(sc.estimator, model, adaptive=True)
        ps, out = np.zeros(paper.PS_SIZE), np.zeros(feed.EO_SIZE)
        for n in range(len(snaps)):
            if not feed.estimate_physical(False, ps, np.ascontiguousarray(bs_rows[n]), np.ascontiguousarray(esv_rows[n]),
                                          np.ascontiguousarray(esw_rows[n]), rc, em, True, out):
                continue
            compared += 1
            assert out[feed.EO_PAYLOAD] == pytest.approx(max(phys.payload_kg[n], 0.0), rel=1e-12, abs=1e-12), n
            assert out[feed.EO_STD] == pytest.approx(phys.mass_std_kg[n], rel=1e-9), n
            used += bs_rows[n, rl.BS_USE] > 0.0
            widened += phys.mass_std_kg[n] > 1.01 * plain.mass_std_kg[n] and bs_rows[n, rl.BS_USE] == 0.0
    assert compared > 2000
    assert used >= 10 and widened >= 10, (used, widened)  # both differences from the raw state are exercised
