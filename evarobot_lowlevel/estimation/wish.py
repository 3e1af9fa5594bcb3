"""Whether an estimate wants the excitation (trajectory.excitation auto).

The rule is sim/feed.py `excitation_wanted`, compiled into the closed loop: it reads the estimator's
state (the estimate's own payload std, the recent data's, a change candidate's age, its wish before).
sim/wish.py `EstimatorWish` applies that same kernel to a live estimator's state, at the diagnostics rate
as the loop does, so the live graph asks when `evarobot sim` would. `excitation_wish` is the part of the rule a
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

