"""Whether an estimate wants the excitation (trajectory.excitation auto).

The rule is sim/feed.py `excitation_wanted`, compiled into the closed loop: it reads the estimator's
state (the estimate's own payload std, the recent data's, a change candidate's age, its wish before).
`EstimatorWish` applies that same kernel to a live estimator's state, at the diagnostics rate as the
loop does, so the live graph asks when `evarobot sim` would. `excitation_wish` is the part of the rule a
published estimate alone shows (plain Python, no compile): what the simulator's and re-estimated bags
write as the estimator's `wants_excitation` (their logs hold the estimates, not the state).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from evarobot_lowlevel.estimation.estimator import Estimate


def excitation_wish(physical: bool, payload_std_kg: float, target_payload_std_kg: float, candidate: bool) -> bool:
    """True when the estimate is not physical (the values are the last good ones held), its payload std is
    not in (0, target] (0: no data yet, paper mode's at the start; NaN: none), or a change candidate is open."""
    return not physical or not 0.0 < payload_std_kg <= target_payload_std_kg or candidate


def wants_excitation(estimate: Estimate, target_payload_std_kg: float) -> bool:
    """`excitation_wish` of one published estimate."""
    return excitation_wish(estimate.physical, estimate.mass_std_kg, target_payload_std_kg, estimate.candidate)


class EstimatorWish:
    """The closed loop's wish (sim/feed.py `excitation_wanted`) on one estimator's state, with its hysteresis."""

    def __init__(self, scenario) -> None:
        """The loop's constants for `scenario` (a Scenario): the estimator's model, the auto thresholds."""
        import numpy as np

        from evarobot_lowlevel.estimation.model import robust_block_s
        from evarobot_lowlevel.sim.feed import EO_SIZE, estimate_model
        from evarobot_lowlevel.trajectory.excitation import excitation_constants

        est, model = scenario.estimator, scenario.estimator_model()
        self.paper = est.mode == 'paper'
        self.em = estimate_model(est, model, False)
        self.xc = excitation_constants(scenario.trajectory, scenario.limits, est.target_payload_std_kg,
                                       scenario.sim.control_period_s,
                                       (est.target_recent_std_kg, est.target_recent_off_std_kg),
                                       round(est.target_candidate_s / robust_block_s(est, model)))
        self.work = np.zeros(EO_SIZE)
        self.wanted = False

    def __call__(self, state) -> bool:
        """The wish for `state` (an EstimatorState), called once per diagnostics as the loop decides."""
        from evarobot_lowlevel.sim.feed import excitation_wanted

        self.wanted = bool(excitation_wanted(self.paper, state.paper, state.block, state.eq_v, state.eq_w, state.rc,
                                             self.em, self.xc, self.wanted, self.work))
        return self.wanted
