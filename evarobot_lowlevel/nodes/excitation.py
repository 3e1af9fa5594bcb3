"""Excitation on demand in the live graph: the estimator's wish and the trajectory node's gate (ROS-free).

The estimator says in its /diagnostics status whether its estimate wants the excitation
(`wants_excitation`: the offline loop's kernel sim/feed.py `excitation_wanted` on its estimator's state,
sim/wish.py `EstimatorWish`; `wants_excitation` here is the part a published estimate shows). The
trajectory node keeps the gate as sim/feed.py `excitation_gate` keeps the offline one, one control period
per cmd_vel it publishes: 1 with `always`; in `auto` 1 while the newest wish heard asks for it, else
fading by XC_DECAY a period and 0 below XC_GATE_FLOOR. A wish older than `stale_s` of stamp time (or none
heard yet) asks for nothing: the gate closes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from evarobot_lowlevel.estimation.wish import wants_excitation
from evarobot_lowlevel.interfaces.contract import WANTS_KEY
from evarobot_lowlevel.sim.summary import EXCITED  # the excitation counts as active while its gate is over this
from evarobot_lowlevel.trajectory.excitation import (EXCITATION_MODES, XC_DECAY, XC_GATE_FLOOR, XC_MODE,
                                                     XC_PEAK, excite)

__all__ = ['WANTS_KEY', 'LiveGate', 'wants_excitation']


@dataclasses.dataclass
class LiveGate:
    """The trajectory node's excitation gate, stepped once per control period it publishes."""

    xc: np.ndarray  # trajectory/excitation.py `excitation_constants`
    period_s: float
    stale_s: float = 2.0
    gate: float = 0.0
    heard_ns: int | None = None  # stamp of the newest wish heard
    first_ns: int | None = None  # stamp of the first step
    wanted: bool = False  # the newest wish heard
    active_s: float = 0.0  # control periods with the gate over EXCITED
    stale: bool = False  # auto: no wish heard within stale_s of stamp time (since the first step, before any)

    @property
    def mode(self) -> str:
        """off, always or auto."""
        return EXCITATION_MODES[int(self.xc[XC_MODE])]

    def hear(self, stamp_ns: int, wanted: bool) -> None:
        """The estimator's wish in its status stamped `stamp_ns` (older stamps than the newest are ignored)."""
        if self.heard_ns is None or stamp_ns >= self.heard_ns:
            self.heard_ns, self.wanted = stamp_ns, wanted

    def step(self, t_ns: int) -> bool:
        """The gate for the step stamped t_ns; True (auto) when the wish has just gone stale, to say so once."""
        if self.first_ns is None:
            self.first_ns = t_ns
        was_stale = self.stale
        since_ns = self.heard_ns if self.heard_ns is not None else self.first_ns
        self.stale = self.mode == 'auto' and t_ns - since_ns > self.stale_s * 1e9  # always needs no wish
        if self.mode == 'always' or (self.mode == 'auto' and self.wanted and not self.stale):
            self.gate = 1.0
        elif self.gate > 0.0:
            self.gate *= self.xc[XC_DECAY]
            self.gate = self.gate if self.gate >= XC_GATE_FLOOR else 0.0
        if self.gate > EXCITED:
            self.active_s += self.period_s
        return self.mode == 'auto' and self.stale and not was_stale

    def apply(self, t_s: float, v_mps: float, w_radps: float) -> tuple[float, float]:
        """v and w of the reference at trajectory time t_s with the excitation at the current gate."""
        if self.gate <= 0.0:
            return v_mps, w_radps
        return excite(t_s, v_mps, w_radps, self.gate, self.xc)

    def peaks(self) -> tuple[float, float]:
        """The v (m/s) and w (rad/s) channels' peaks."""
        return float(self.xc[XC_PEAK]), float(self.xc[XC_PEAK + 1])
