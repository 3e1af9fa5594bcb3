"""The excitation wish of trajectory.excitation auto on an estimator's state: the loop's constants and its rule.

The rule is `sim/feed.py` `excitation_wanted`, compiled into the closed loop. `auto_constants` builds the
XC_ constants the loop runs it with (`sim/run.py` `prepare`), and `EstimatorWish` applies the same kernel
to a live estimator's state (estimator_node), once per diagnostics as the loop decides, with the same
hysteresis, so the live graph asks when `evarobot sim` would.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.estimation.model import robust_block_s
from evarobot_lowlevel.sim.feed import EO_SIZE, WISH_OFF, estimate_model, excitation_wanted
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.trajectory.excitation import excitation_constants


def auto_constants(scenario: Scenario) -> NDArray[np.float64]:
    """The XC_ vector of `scenario`: the excitation, the command limits and the auto thresholds."""
    est = scenario.estimator
    return excitation_constants(scenario.trajectory, scenario.limits, est.target_payload_std_kg,
                                scenario.sim.control_period_s, (est.target_recent_std_kg, est.target_recent_off_std_kg),
                                round(est.target_candidate_s / robust_block_s(est, scenario.estimator_model())))


class EstimatorWish:
    """The closed loop's wish (`excitation_wanted`) on one estimator's state, with its hysteresis."""

    def __init__(self, scenario: Scenario) -> None:
        """The loop's constants for `scenario`: the estimator's model, the auto thresholds."""
        self.paper = scenario.estimator.mode == 'paper'
        self.em = estimate_model(scenario.estimator, scenario.estimator_model(), False)
        self.xc = auto_constants(scenario)
        self.work = np.zeros(EO_SIZE)
        self.wanted = WISH_OFF  # the last wish and its rule (feed.WISH_*)

    def reset(self) -> None:
        """Forget the last wish (a fresh estimator)."""
        self.wanted = WISH_OFF

    def __call__(self, state) -> bool:
        """The wish for `state` (an EstimatorState), called once per diagnostics as the loop decides."""
        self.wanted = float(excitation_wanted(self.paper, state.paper, state.block, state.eq_v, state.eq_w, state.rc,
                                              self.em, self.xc, self.wanted, self.work))
        return self.wanted > WISH_OFF
