"""Whether an estimate wants the excitation (trajectory.excitation auto): the one rule of the loop and the nodes.

Plain Python, so that estimator_node calls it without compiling anything; sim/feed.py wraps it with
`_jit.inline_kernel` for the closed loop (`excitation_wanted`), so both apply the same rule.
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
