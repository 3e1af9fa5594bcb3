"""Wheel encoders as a motor driver reads them: quadrature edges of the motor shaft, and speed from counts.

The encoder counts edges of the motor shaft; through the gear, counts_per_rev = lines x 4 x eta edges
per wheel turn, so count = floor(eta * theta_wheel / (2 pi eta / counts_per_rev)) = floor(theta / q),
q = 2 pi / counts_per_rev. Within one control period the angle is taken as linear in time, which places
each edge; the driver's capture timer stamps the last edge with `edge_timer_resolution_s`.

Speed methods (`encoder.velocity_method`), evaluated once per control period h at t1 = t0 + h:
- `difference`: (count(t1) - count(t0)) q / h, a 2.55 rad/s step at 2464 counts and 1 ms;
- `mt` (M/T, edge timing): (count now - count at the previous speed edge) q / (time of the last edge -
  time of the previous speed edge): the mean speed between two edges, exact up to the timer. With no
  edge in the period the speed is held, but bounded by q / (t1 - time of the last edge), which it
  cannot exceed (else an edge would have come), so it decays to 0 when the wheel stops.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel._jit import kernel
from evarobot_lowlevel.state_layouts import Layout

METHOD_MT, METHOD_DIFFERENCE = 0.0, 1.0
METHOD_CODES = {'mt': METHOD_MT, 'difference': METHOD_DIFFERENCE}

# Driver state of one wheel, and of both (one wheel's row each).
WHEEL = Layout('DW_', (
    ('DW_ANGLE', 1, 'true angle at the last sample, for edge timing (rad)'),
    ('DW_COUNT', 1, 'count'),
    ('DW_EDGE_T', 1, 'time of the last edge (s)'),
    ('DW_MT_T', 1, 'time of the edge the last M/T speed was taken at (s)'),
    ('DW_MT_COUNT', 1, 'count at that edge'),
    ('DW_VEL', 1, 'last speed (rad/s)'),
))
DRIVER = Layout('DS_', (
    ('DS_LEFT', WHEEL.size, 'left wheel (DW_*)'),
    ('DS_RIGHT', WHEEL.size, 'right wheel (DW_*)'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
DW_ANGLE = 0  # 1 slot: true angle at the last sample, for edge timing (rad)
DW_COUNT = 1  # 1 slot: count
DW_EDGE_T = 2  # 1 slot: time of the last edge (s)
DW_MT_T = 3  # 1 slot: time of the edge the last M/T speed was taken at (s)
DW_MT_COUNT = 4  # 1 slot: count at that edge
DW_VEL = 5  # 1 slot: last speed (rad/s)
DW_SIZE = 6
DS_LEFT = 0  # 6 slots: left wheel (DW_*)
DS_RIGHT = 6  # 6 slots: right wheel (DW_*)
DS_SIZE = 12
# --- end of generated ---


@kernel
def encoder_wheel(ds: np.ndarray, base: int, angle_rad: float, t0_s: float, h: float, counts_per_rev: float,
                  method: float, timer_res_s: float) -> tuple[float, float]:
    """Count the edges of one wheel over [t0, t0 + h]; returns (position, speed) the driver reports."""
    q = 2.0 * math.pi / counts_per_rev
    return encoder_step(ds, base, angle_rad, t0_s, h, q, counts_per_rev / (2.0 * math.pi), method, timer_res_s,
                        1.0 / timer_res_s if timer_res_s > 0.0 else 0.0)


@kernel
def encoder_step(ds: np.ndarray, base: int, angle_rad: float, t0_s: float, h: float, q: float, inv_q: float,
                 method: float, timer_res_s: float, inv_res: float) -> tuple[float, float]:
    """`encoder_wheel` with the count step q = 2 pi / counts_per_rev, 1/q and 1/timer resolution given
    (the 1 kHz path: no divisions but the edge's place and the M/T quotient)."""
    a0 = ds[base + DW_ANGLE]
    c0 = ds[base + DW_COUNT]
    c1 = math.floor(angle_rad * inv_q)
    if c1 != c0 and angle_rad != a0:
        boundary = c1 * q if c1 > c0 else (c1 + 1.0) * q  # the last edge crossed in this period
        frac = min(max((boundary - a0) / (angle_rad - a0), 0.0), 1.0)
        t_edge = t0_s + frac * h
        if timer_res_s > 0.0:
            t_edge = math.floor(t_edge * inv_res) * timer_res_s
        ds[base + DW_EDGE_T] = t_edge
    if method == METHOD_DIFFERENCE:
        vel = (c1 - c0) * q * (1.0 / h)
    else:
        vel = ds[base + DW_VEL]
        if c1 != ds[base + DW_MT_COUNT]:
            span = ds[base + DW_EDGE_T] - ds[base + DW_MT_T]
            if span > 0.0:
                vel = (c1 - ds[base + DW_MT_COUNT]) * q / span
            ds[base + DW_MT_COUNT] = c1
            ds[base + DW_MT_T] = ds[base + DW_EDGE_T]
        else:
            bound = q / max(t0_s + h - ds[base + DW_MT_T], 1e-12)
            vel = min(max(vel, -bound), bound)
    ds[base + DW_ANGLE] = angle_rad
    ds[base + DW_COUNT] = c1
    ds[base + DW_VEL] = vel
    return c1 * q, vel


def initial_driver_state(angle_l: float, angle_r: float, vel_l: float, vel_r: float,
                         counts_per_rev: float) -> np.ndarray:
    """Driver state at t = 0: the wheels at angles on an edge (or just past it), moving at the given speeds."""
    ds = np.zeros(DS_SIZE)
    for base, angle, vel in ((DS_LEFT, angle_l, vel_l), (DS_RIGHT, angle_r, vel_r)):
        count = math.floor(angle / (2.0 * math.pi / counts_per_rev)) if counts_per_rev > 0 else 0.0
        ds[base + DW_ANGLE] = angle
        ds[base + DW_COUNT] = count
        ds[base + DW_MT_COUNT] = count
        ds[base + DW_VEL] = vel
    return ds


def stamp_jitter_ns(std_s: float, seed: int, count: int) -> np.ndarray:
    """Stamp noise of the first `count` joint_states samples in integer ns (Gaussian, own seeded stream)."""
    if std_s <= 0.0:
        return np.zeros(count, np.int64)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 0x57A4])))
    return np.rint(rng.standard_normal(count) * std_s * 1e9).astype(np.int64)
