"""Excitation on demand: a small multisine added to v_ref and w_ref while the estimate needs information.

The signal is a fixed function of time (harmonic multisine, Schroeder phases), so seeds, batch mode and
runs in pieces stay reproducible. Each channel (v, w) has `excitation_components` sines; the 2N
frequencies are consecutive multiples of one base frequency over the band, v taking the even and w the
odd ones, so the two channels share no frequency. Each channel is scaled so that its peak over one
period is its amplitude, and clipped to it. A gate in [0, 1] (sim/feed.py `excitation_gate`) scales
it: 0 with `off` (nothing changes), 1 with `always`, and in `auto` 1 while the estimate needs it
(sim/feed.py `excitation_wanted`), then fading out with `excitation_fade_s`. Where the reference is
near a velocity limit the sum is cut at `limit_margin` of the limit (never the reference itself).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel._jit import inline_kernel
from evarobot_lowlevel.state_layouts import Layout

EXCITATION_MODES = ('off', 'always', 'auto')
XC_MAX_COMPONENTS = 8  # sines per channel at most
XC_GATE_FLOOR = 1e-3  # a fading gate below this is 0 (no cost, nothing added)
PEAK_SAMPLES = 20000  # samples of one period the peak is taken over

CONSTANTS = Layout('XC_', (
    ('XC_MODE', 1, 'index in EXCITATION_MODES: 0 off, 1 always, 2 auto'),
    ('XC_N', 1, 'sines per channel'),
    ('XC_TARGET_STD', 1, 'auto: the payload std (kg) above which it is on'),
    ('XC_DECAY', 1, "auto: the gate's factor per control period while it fades"),
    ('XC_V_LIM', 2, 'v_ref plus excitation is cut to [low, high] (m/s; +-inf without limits)'),
    ('XC_W_LIM', 2, 'w_ref plus excitation is cut to [low, high] (rad/s)'),
    ('XC_PEAK', 2, 'peak of the v and w channels (clip)'),
    ('XC_V_OMEGA', XC_MAX_COMPONENTS, 'v channel: angular frequencies (rad/s)'),
    ('XC_V_PHASE', XC_MAX_COMPONENTS, 'v channel: phases (rad)'),
    ('XC_V_AMP', XC_MAX_COMPONENTS, 'v channel: amplitudes (m/s)'),
    ('XC_W_OMEGA', XC_MAX_COMPONENTS, 'w channel: angular frequencies (rad/s)'),
    ('XC_W_PHASE', XC_MAX_COMPONENTS, 'w channel: phases (rad)'),
    ('XC_W_AMP', XC_MAX_COMPONENTS, 'w channel: amplitudes (rad/s)'),
    ('XC_RECENT_STD', 2, "auto: the recent window's payload std (kg) over which it switches on, and under which "
     'it may switch off (0: not used)'),
    ('XC_CAND_BLOCKS', 1, "auto: blocks of a change candidate's life during which it asks for it (0: all)"),
))

# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
XC_MODE = 0  # 1 slot: index in EXCITATION_MODES: 0 off, 1 always, 2 auto
XC_N = 1  # 1 slot: sines per channel
XC_TARGET_STD = 2  # 1 slot: auto: the payload std (kg) above which it is on
XC_DECAY = 3  # 1 slot: auto: the gate's factor per control period while it fades
XC_V_LIM = 4  # 2 slots: v_ref plus excitation is cut to [low, high] (m/s; +-inf without limits)
XC_W_LIM = 6  # 2 slots: w_ref plus excitation is cut to [low, high] (rad/s)
XC_PEAK = 8  # 2 slots: peak of the v and w channels (clip)
XC_V_OMEGA = 10  # 8 slots: v channel: angular frequencies (rad/s)
XC_V_PHASE = 18  # 8 slots: v channel: phases (rad)
XC_V_AMP = 26  # 8 slots: v channel: amplitudes (m/s)
XC_W_OMEGA = 34  # 8 slots: w channel: angular frequencies (rad/s)
XC_W_PHASE = 42  # 8 slots: w channel: phases (rad)
XC_W_AMP = 50  # 8 slots: w channel: amplitudes (rad/s)
XC_RECENT_STD = 58  # 2 slots: auto: the recent window's payload std (kg) over which it switches on, and under which it may switch off (0: not used)
XC_CAND_BLOCKS = 60  # 1 slot: auto: blocks of a change candidate's life during which it asks for it (0: all)
XC_SIZE = 61
# --- end of generated ---


def frequencies_hz(n: int, low_hz: float, high_hz: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The v and w frequencies: 2n consecutive multiples of a base frequency, spread over [low, high]."""
    base = (high_hz - low_hz) / (2 * n - 1) if n > 1 else high_hz - low_hz
    base = base if base > 0.0 else low_hz
    first = max(1, int(round(low_hz / base)))
    freqs = (first + np.arange(2 * n)) * base
    return freqs[0::2], freqs[1::2]


def schroeder_phases(n: int) -> NDArray[np.float64]:
    """Schroeder's low-crest phases of an n-sine multisine: -pi i (i - 1) / n."""
    i = np.arange(1, n + 1, dtype=np.float64)
    return -math.pi * i * (i - 1.0) / n


@functools.lru_cache(maxsize=64)
def _unit_peak(freqs_hz: tuple[float, ...]) -> float:
    """The peak over one period of the unit-amplitude multisine on `freqs_hz` (Schroeder phases).

    Kept per frequency set: it is the same for every robot of a batch, and 20 000 samples of n sines
    cost about a millisecond, a fifth of batch mode's set-up when computed per robot.
    """
    freqs = np.array(freqs_hz)
    omega = 2.0 * math.pi * freqs
    base = float(np.min(np.diff(freqs))) / 2.0 if len(freqs) > 1 else float(freqs[0])
    t = np.arange(PEAK_SAMPLES) / (PEAK_SAMPLES * base)
    return float(np.max(np.abs(np.sin(np.outer(t, omega) + schroeder_phases(len(freqs))).sum(axis=1))))


def _channel(freqs_hz: NDArray[np.float64], amplitude: float) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                                        NDArray[np.float64]]:
    """Angular frequencies, phases and amplitudes of one channel with its peak over one period at `amplitude`."""
    omega = 2.0 * math.pi * freqs_hz
    phase = schroeder_phases(len(freqs_hz))
    peak = _unit_peak(tuple(float(f) for f in freqs_hz))
    return omega, phase, np.full(len(freqs_hz), amplitude / peak if peak > 0.0 else 0.0)


def excitation_constants(params, limits, target_payload_std_kg: float, control_period_s: float,
                         recent_std_kg: tuple[float, float] = (0.0, 0.0), candidate_blocks: float = 0.0
                         ) -> NDArray[np.float64]:
    """The XC_ vector of `params` (TrajectoryParams), the command limits (LimitParams) and the auto thresholds."""
    xc = np.zeros(CONSTANTS.size)
    xc[XC_MODE] = float(EXCITATION_MODES.index(params.excitation))
    n = params.excitation_components
    xc[XC_N] = float(n)
    xc[XC_TARGET_STD] = target_payload_std_kg
    xc[XC_RECENT_STD], xc[XC_RECENT_STD + 1] = recent_std_kg
    xc[XC_CAND_BLOCKS] = candidate_blocks
    xc[XC_DECAY] = math.exp(-control_period_s / params.excitation_fade_s)
    margin = params.limit_margin
    for at, on, low, high in ((XC_V_LIM, limits.linear_has_velocity_limits, limits.linear_min_velocity_mps,
                               limits.linear_max_velocity_mps),
                              (XC_W_LIM, limits.angular_has_velocity_limits, limits.angular_min_velocity_radps,
                               limits.angular_max_velocity_radps)):
        xc[at], xc[at + 1] = (margin * low, margin * high) if on else (-math.inf, math.inf)
    f_v, f_w = frequencies_hz(n, params.excitation_band_low_hz, params.excitation_band_high_hz)
    for freqs, amplitude, at_peak, at_omega, at_phase, at_amp in (
            (f_v, params.excitation_v_mps, XC_PEAK, XC_V_OMEGA, XC_V_PHASE, XC_V_AMP),
            (f_w, params.excitation_w_radps, XC_PEAK + 1, XC_W_OMEGA, XC_W_PHASE, XC_W_AMP)):
        omega, phase, amp = _channel(freqs, amplitude)
        xc[at_peak] = amplitude
        xc[at_omega : at_omega + n], xc[at_phase : at_phase + n], xc[at_amp : at_amp + n] = omega, phase, amp
    return xc


@inline_kernel
def multisine(t: float, xc: np.ndarray) -> tuple[float, float]:
    """The v (m/s) and w (rad/s) excitation at time t at gate 1, each clipped to its peak."""
    ev, ew = 0.0, 0.0
    for i in range(int(xc[XC_N])):
        ev += xc[XC_V_AMP + i] * math.sin(xc[XC_V_OMEGA + i] * t + xc[XC_V_PHASE + i])
        ew += xc[XC_W_AMP + i] * math.sin(xc[XC_W_OMEGA + i] * t + xc[XC_W_PHASE + i])
    pv, pw = xc[XC_PEAK], xc[XC_PEAK + 1]
    return min(max(ev, -pv), pv), min(max(ew, -pw), pw)


@inline_kernel
def _cut(ref: float, value: float, low: float, high: float) -> float:
    """`value` cut to [low, high], but never beyond the reference `ref` itself."""
    if value > high:
        return max(ref, high)
    if value < low:
        return min(ref, low)
    return value


@inline_kernel  # inlined: the loop's contracted arithmetic reaches across the call (_jit.inline_kernel)
def excite(t: float, v: float, w: float, gate: float, xc: np.ndarray) -> tuple[float, float]:
    """v_ref and w_ref with the excitation at `gate` added, kept within limit_margin of the velocity limits."""
    ev, ew = multisine(t, xc)
    return (_cut(v, v + gate * ev, xc[XC_V_LIM], xc[XC_V_LIM + 1]),
            _cut(w, w + gate * ew, xc[XC_W_LIM], xc[XC_W_LIM + 1]))
