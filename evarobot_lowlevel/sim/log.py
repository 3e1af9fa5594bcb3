"""What one offline run records: per-step signals and the estimator's output at its publish rate."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclasses.dataclass
class TrueInertia:
    """The plant's true mass properties from `time_s` on (start, and every payload change)."""

    time_s: float
    mass_kg: float
    com_x_m: float
    inertia_kg_m2: float
    payload_kg: float


@dataclasses.dataclass
class EstimateLog:
    """Estimator output sampled at `publish_rate_hz` (rows at times `time_s`)."""

    mode: str
    time_s: Array
    mass_kg: Array
    payload_kg: Array
    d_m: Array
    inertia_kg_m2: Array  # J_t from the angular input gain, without d
    inertia_with_d_kg_m2: Array  # J_t from the Coriolis coefficient, with d
    mass_std_kg: Array
    d_std_m: Array
    inertia_std_kg_m2: Array
    e_v: Array  # prediction error of v, eq. (23), m/s
    e_w: Array  # prediction error of w, rad/s
    excitation: Array  # smallest information ratio over parameters (robust), trace P (paper)
    changes: Array  # payload changes detected so far (robust)
    candidate: Array | None = None  # 1 while a change candidate is the output (robust); None: zeros
    mass_drift_share: Array | None = None  # drift check's share in the mass and d interval (robust); None: zeros
    inertia_drift_share: Array | None = None  # the same for the inertia interval (robust); None: zeros
    # 1 where the estimate wants the excitation (estimation/wish.py), as the live estimator's /diagnostics
    # say; None: not known (bags written without it, synthetic logs)
    wants_excitation: Array | None = None

    def __post_init__(self) -> None:
        """Rows without the robust output's flags (paper mode, older bags) get zeros."""
        for name in ('candidate', 'mass_drift_share', 'inertia_drift_share'):
            if getattr(self, name) is None:
                setattr(self, name, np.zeros(len(self.time_s)))


@dataclasses.dataclass
class SimLog:
    """One run: N = steps + 1 samples at t_k = k * period; [left, right] order as joint_states."""

    period_s: float
    time_s: Array  # (N,)
    joint_pos_rad: Array  # (N, 2) encoder positions
    joint_vel_rad_s: Array  # (N, 2) wheel speeds as the driver reports them
    joint_effort_nm: Array  # (N, 2) eta*K_t*i, torque from the measured current
    voltage_v: Array  # (N, 2) voltage applied over [t_k, t_k+1) (last row repeats)
    cmd_vel: Array  # (N, 2) commanded v (m/s), w (rad/s)
    ref_pose: Array  # (N, 3) reference x, y, yaw
    true_state: Array  # (N, 5) true x, y, yaw, v, w of P
    odom: Array  # (N, 5) wheel odometry x, y, yaw, v, w of P
    estimates: EstimateLog
    true_inertia: list[TrueInertia]
    scenario: dict[str, object] = dataclasses.field(default_factory=dict)
    # One row per joint_states sample as published (sim.kernel J_* columns: stamp s, position, velocity,
    # effort, mean voltage since the previous sample), or None: every step is a sample.
    joint_states: Array | None = None
    # (N,) the excitation's gate in [0, 1] at each step (trajectory/excitation.py), or None: not recorded.
    excitation_gate: Array | None = None

    @property
    def steps(self) -> int:
        """Number of control periods simulated."""
        return len(self.time_s) - 1
