"""Sample times from jittered stamps: the driver samples on its own clock, the stamps carry noise.

joint_states stamps often come from when a message was read, not when the wheels were sampled, so
they jitter around a regular sampling clock. The interval between two stamps then has twice the
stamp variance, and the block equations divide by it: a 1 ms jitter at 100 Hz biases the payload by
about -0.1 kg. An alpha-beta tracker of the sampling clock recovers the sample times:

    n = round((stamp - t_hat) / T_hat)          periods since the last sample (lost samples: n > 1)
    e = stamp - (t_hat + n T_hat)               innovation
    t_hat <- t_hat + n T_hat + alpha e,   T_hat <- T_hat + beta e / n

with alpha = 2/N, beta = 1/N^2 (critically damped, N = stamp_filter_s / T samples): the recovered
times' noise is about the jitter / sqrt(N), that of the intervals about 2 jitter / N. An innovation
beyond 0.45 T (a clock step, a pause that shifts the phase) restarts the tracker at the stamp, so it
needs a jitter below about T / 10 (at 1 kHz and 1 ms jitter the samples reorder: no tracker helps).
Exact regular stamps pass unchanged.
"""

from __future__ import annotations

import math

from evarobot_lowlevel._jit import inline_kernel


@inline_kernel
def clock_gains(filter_s: float, period_s: float) -> tuple[float, float]:
    """(alpha, beta) for a tracker time constant `filter_s` at nominal period `period_s`; (1, 0) = off."""
    if filter_s <= 0.0:
        return 1.0, 0.0
    n = max(filter_s / period_s, 2.0)
    return 2.0 / n, 1.0 / (n * n)


@inline_kernel
def clock_step(t_hat: float, period_hat: float, stamp: float, alpha: float, beta: float,
               inv_nominal: float) -> tuple[float, float]:
    """One stamp: the new (t_hat, period_hat); the sample's recovered time is the new t_hat.

    n is counted in nominal periods (`inv_nominal` = 1 / nominal period): no division on the 1 kHz path.
    """
    n = max(math.floor((stamp - t_hat) * inv_nominal + 0.5), 1.0)
    pred = t_hat + n * period_hat
    e = stamp - pred
    if alpha >= 1.0 or abs(e) > 0.45 * period_hat:
        return stamp, period_hat
    return pred + alpha * e, period_hat + (beta * e if n == 1.0 else beta * e / n)
