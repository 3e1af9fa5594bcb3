"""A plausible synthetic SimLog (figure-eight, payload step) for bag tests and benchmarks, no simulator needed."""

from __future__ import annotations

import numpy as np

from evarobot_lowlevel.sim.log import EstimateLog, SimLog, TrueInertia

ROBOT_MASS_KG = 13.402
WHEEL_RADIUS_M = 0.085
TRACK_M = 0.38


def synthetic_log(duration_s: float = 0.5, period_s: float = 1e-3, *, payload_kg: float = 10.0,
                  payload_at_s: float | None = None, publish_rate_hz: float = 50.0, seed: int = 0,
                  mode: str = 'robust') -> SimLog:
    """A SimLog of `duration_s` at `period_s` with noisy but consistent signals and estimates."""
    rng = np.random.default_rng(seed)
    n = int(round(duration_s / period_s)) + 1
    t = np.arange(n) * period_s
    amp, period_eight = 6.0, 60.0
    om = 2 * np.pi / period_eight
    x, y = 1 + amp * np.sin(om * t), 1 + amp * np.sin(2 * om * t)
    dx, dy = amp * om * np.cos(om * t), 2 * amp * om * np.cos(2 * om * t)
    ddx, ddy = -amp * om**2 * np.sin(om * t), -4 * amp * om**2 * np.sin(2 * om * t)
    yaw = np.arctan2(dy, dx)
    v = np.hypot(dx, dy)
    w = (dx * ddy - dy * ddx) / np.maximum(v**2, 1e-9)
    ref = np.column_stack([x, y, yaw])
    true = np.column_stack([x + 0.01 * np.sin(3 * t), y - 0.01, yaw + 0.001, v + 0.002 * rng.standard_normal(n), w])
    odom = true + np.column_stack([0.001 * t, 0.0005 * t, 0 * t, 0 * t, 0 * t])
    wheel = np.column_stack([(v - w * TRACK_M / 2), (v + w * TRACK_M / 2)]) / WHEEL_RADIUS_M
    vel = wheel + 0.01 * rng.standard_normal((n, 2))
    pos = np.cumsum(vel, axis=0) * period_s
    effort = 0.5 + 0.1 * rng.standard_normal((n, 2))
    volt = np.clip(0.7 * wheel + 2 * effort, -12.0, 12.0)
    volt[::97] = 12.0  # some saturated steps
    payload_at = 0.0 if payload_at_s is None else payload_at_s
    entries = [TrueInertia(0.0, ROBOT_MASS_KG + (payload_kg if payload_at_s is None else 0.0), -0.02, 1.1, 0.0)]
    if payload_at_s is not None:
        entries.append(TrueInertia(payload_at, ROBOT_MASS_KG + payload_kg, -0.05, 1.4, payload_kg))
    elif payload_kg:
        entries[0].payload_kg = payload_kg
    te = np.arange(1, int(np.floor(duration_s * publish_rate_hz)) + 1) / publish_rate_hz
    k = len(te)
    true_pl = np.where(te >= payload_at, payload_kg, 0.0) if payload_at_s is not None else np.full(k, payload_kg)
    payload = true_pl + (1.0 + 0.2 * rng.standard_normal(k)) * np.exp(-te)
    est = EstimateLog(
        mode=mode, time_s=te, mass_kg=ROBOT_MASS_KG + payload, payload_kg=payload,
        d_m=0.03 + 0.002 * rng.standard_normal(k), inertia_kg_m2=1.3 + 0.05 * rng.standard_normal(k),
        inertia_with_d_kg_m2=1.35 + 0.1 * rng.standard_normal(k), mass_std_kg=0.1 + np.exp(-te),
        d_std_m=np.full(k, 0.01), inertia_std_kg_m2=np.full(k, 0.1), e_v=1e-3 * rng.standard_normal(k),
        e_w=1e-3 * rng.standard_normal(k), excitation=np.linspace(0.5, 20.0, k),
        changes=(te >= payload_at).astype(np.float64) if payload_at_s is not None else np.zeros(k))
    return SimLog(period_s=period_s, time_s=t, joint_pos_rad=pos, joint_vel_rad_s=vel, joint_effort_nm=effort,
                  voltage_v=volt, cmd_vel=np.column_stack([v, w]), ref_pose=ref, true_state=true, odom=odom,
                  estimates=est, true_inertia=entries, scenario={'synthetic': True, 'payload_kg': payload_kg})
