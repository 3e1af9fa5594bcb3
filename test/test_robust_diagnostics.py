"""The estimator says which hypothesis it publishes and how far the drift check widened its interval.

`candidate` is 1 while a change candidate is the output (not yet committed); `mass_drift_share` and
`inertia_drift_share` are the drift check's share pi (`robust_drift`): 0 where the interval is the
estimate's own. They go to the sim's log, the bags' /diagnostics and estimator_node's /diagnostics.
"""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from evarobot_lowlevel.estimation.estimator import physical
from evarobot_lowlevel.estimation.extract import from_robust
from evarobot_lowlevel.estimation.model import robust_constants
from evarobot_lowlevel.estimation.robust import estimator as rb
from evarobot_lowlevel.estimation.robust import layout as rl
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import Stepper, extract_snapshots, simulate

# 4 -> 5 kg at 20 s: the drift check widens the interval; 2 -> 6 kg at 25 s: a candidate is the output
# (a 6 kg change's Wald statistic is over change_commit once its candidate holds enough data: no output phase).
CHANGE = {'payload.mass_kg': 4.0, 'payload.changes': '20:5', 'sim.duration_s': 50.0, 'disturbance.seed': 7601}
BIG_CHANGE = {**CHANGE, 'payload.mass_kg': 2.0, 'payload.changes': '25:6', 'disturbance.seed': 31}


def _rows(overrides: dict) -> tuple[Scenario, np.ndarray]:
    sc = Scenario().with_overrides(overrides)
    run = Stepper(sc, log_steps=False)
    run.advance(run.steps + 1)
    return sc, run.est_log


def test_flags_follow_the_output_row_by_row() -> None:
    used, widened_rows = 0, 0
    for overrides in (CHANGE, BIG_CHANGE):
        sc, snaps = _rows(overrides)
        model = sc.estimator_model()
        rc = robust_constants(sc.estimator, model)
        b, e = rl.BS_SIZE, rl.ES_SNAP
        esv, esw = snaps[:, b : b + e], snaps[:, b + e : b + 2 * e]
        _, extra = extract_snapshots(sc.estimator, model, snaps)
        use = snaps[:, rl.BS_USE] > 0.0
        np.testing.assert_array_equal(extra['candidate'], use.astype(np.float64))
        share = np.zeros((len(snaps), 2))
        raw = physical(sc.estimator, model, rc, snaps, share)
        np.testing.assert_array_equal(extra['mass_drift_share'], share[:, 0])
        np.testing.assert_array_equal(extra['inertia_drift_share'], share[:, 1])
        own = from_robust(model, esv[:, rl.ES_THETA : rl.ES_THETA + 3], esw[:, rl.ES_THETA : rl.ES_THETA + 3],
                          rb.covariance(esv, rc, rl.RC_EQ_V), rb.covariance(esw, rc, rl.RC_EQ_W))
        assert ((share >= 0.0) & (share < 1.0)).all()
        assert not (share[use] > 0.0).any()  # no widening while the candidate is the output
        quiet, widened = ~use & (share[:, 0] == 0.0), ~use & (share[:, 0] > 0.0)
        # the estimate's own interval; to 1e-12, as `output` and `covariance` are two callers of the covariance
        # kernel that the compiler may fuse differently (their last bits differ, test_batch.py)
        np.testing.assert_allclose(raw.mass_std_kg[quiet], own.mass_std_kg[quiet], rtol=1e-12, atol=0.0)
        assert (raw.mass_std_kg[widened] > own.mass_std_kg[widened]).all()
        wide_w = ~use & (share[:, 1] > 0.0)
        assert (raw.inertia_std_kg_m2[wide_w] > own.inertia_std_kg_m2[wide_w]).all()
        used += use.sum()
        widened_rows += widened.sum()
    assert used >= 10 and widened_rows >= 10, (used, widened_rows)


def test_paper_mode_reports_no_candidate_and_no_widening() -> None:
    sc = Scenario().with_overrides({**CHANGE, 'estimator.mode': 'paper', 'sim.duration_s': 5.0})
    est = simulate(sc).estimates
    assert not est.candidate.any() and not est.mass_drift_share.any() and not est.inertia_drift_share.any()


def test_bag_diagnostics_carry_the_flags(tmp_path) -> None:
    log = simulate(Scenario().with_overrides(CHANGE))
    est = log.estimates
    assert (est.mass_drift_share > 0.0).any()
    bag = tmp_path / 'bag'
    write_sim_bag(bag, log)
    seen_share, n = 0, 0
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            status = next(s for s in msg.status if s.name == '/estimator')
            values = {kv.key: kv.value for kv in status.values}
            row = int(np.argmin(np.abs(est.time_s - t_ns / 1e9)))
            assert values['candidate'] == str(int(est.candidate[row]))
            assert float(values['mass_drift_share']) == pytest.approx(est.mass_drift_share[row], rel=1e-8, abs=0.0)
            assert float(values['inertia_drift_share']) == pytest.approx(est.inertia_drift_share[row], rel=1e-8,
                                                                          abs=0.0)
            seen_share += float(values['mass_drift_share']) > 0.0
            n += 1
    assert n >= 45 and seen_share >= 3, (n, seen_share)  # 1 Hz over 50 s; the interval is wide for seconds
