"""Reference trajectories with analytic v_ref and w_ref: figure eight [7], circle, straight line.

A reference can be slowed down in time along the same path (`Trajectory(params, time_stretch=k)`:
pose at t is the original pose at t/k, velocities divided by k); `scaling.py` chooses k.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel._jit import inline_kernel, kernel
from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.parameters import Parameters, param
from evarobot_lowlevel.state_layouts import Layout
from evarobot_lowlevel.trajectory.excitation import EXCITATION_MODES, XC_MAX_COMPONENTS

KINDS = ('eight', 'circle', 'line')
# Reference constant vector.
REFERENCE = Layout('TC_', (
    ('TC_KIND', 1, 'index in KINDS'),
    ('TC_X0', 1, 'start x (m)'),
    ('TC_Y0', 1, 'start y (m)'),
    ('TC_A', 1, 'eight: amplitude A (m)'),
    ('TC_T', 1, 'eight: period T (s)'),
    ('TC_RADIUS', 1, 'circle: radius (m)'),
    ('TC_SPEED', 1, 'circle and line: speed (m/s)'),
    ('TC_HEADING', 1, 'circle and line: initial heading (rad)'),
    ('TC_SCALE', 1, '1 / time stretch'),
))
# --- generated from the table above by `python -m evarobot_lowlevel.state_layouts`: do not edit ---
TC_KIND = 0  # 1 slot: index in KINDS
TC_X0 = 1  # 1 slot: start x (m)
TC_Y0 = 2  # 1 slot: start y (m)
TC_A = 3  # 1 slot: eight: amplitude A (m)
TC_T = 4  # 1 slot: eight: period T (s)
TC_RADIUS = 5  # 1 slot: circle: radius (m)
TC_SPEED = 6  # 1 slot: circle and line: speed (m/s)
TC_HEADING = 7  # 1 slot: circle and line: initial heading (rad)
TC_SCALE = 8  # 1 slot: 1 / time stretch
TC_SIZE = 9
# --- end of generated ---


@dataclasses.dataclass(frozen=True)
class TrajectoryParams(Parameters):
    """Which reference and its shape; the eight is x0 + A sin(2 pi t/T), y0 + A sin(4 pi t/T)."""

    section = 'trajectory'
    kind: str = param('eight', doc='reference shape', choices=KINDS)
    x0_m: float = param(1.0, -1e4, 1e4, 'start x (paper: 1 m)')
    y0_m: float = param(1.0, -1e4, 1e4, 'start y (paper: 1 m)')
    amplitude_m: float = param(6.0, 0.01, 1e3, 'eight: A (docs/model.md: 6 m)')
    period_s: float = param(60.0, 0.1, 1e5, 'eight: T (docs/model.md: 60 s)')
    radius_m: float = param(3.0, 0.01, 1e3, 'circle: radius')
    speed_mps: float = param(1.0, 0.0, 10.0, 'circle and line: speed')
    heading_rad: float = param(0.0, -math.pi, math.pi, 'circle and line: initial heading')
    time_scaling: str = param('auto', doc='auto = slow the reference down in time until the limits and the '
                              'motors allow it; off = keep it and warn', choices=('auto', 'off'))
    limit_margin: float = param(0.95, 0.05, 1.0, 'share of each velocity and acceleration limit the reference '
                                'may use')
    voltage_margin: float = param(0.8, 0.05, 1.0, 'share of the supply voltage the reference may need; the '
                                  'rest is left for the PI')
    excitation: str = param('off', doc='a small multisine added to v_ref and w_ref for the estimator '
                            '(trajectory/excitation.py): off; always; auto = while the estimate\'s own payload std is above '
                            'estimator.target_payload_std_kg, a change is being confirmed or the recent data lack '
                            'information (estimator.target_recent_std_kg), fading out after',
                            choices=EXCITATION_MODES)
    excitation_type: str = param('multisine', doc='excitation signal: sines at fixed frequencies, Schroeder '
                                 'phases', choices=('multisine',))
    excitation_v_mps: float = param(0.05, 0.0, 1.0, 'excitation: peak added to v_ref')
    excitation_w_radps: float = param(0.0, 0.0, 3.0, 'excitation: peak added to w_ref (0: v only; a heading turned by w stays when the gate closes)')
    excitation_band_low_hz: float = param(2.0, 0.01, 100.0, 'excitation: lowest frequency (the band the wheel '
                                          'loop follows)')
    excitation_band_high_hz: float = param(4.0, 0.01, 100.0, 'excitation: highest frequency')
    excitation_components: int = param(4, 1, XC_MAX_COMPONENTS, 'excitation: sines per channel (v, w)')
    excitation_fade_s: float = param(2.0, 0.001, 1e4, 'excitation auto: time constant of the fade-out once the '
                                     'estimate is good')

    def __post_init__(self) -> None:
        """YAML 1.1 reads an unquoted `off` as false: take it as meant; the excitation band low <= high."""
        if self.time_scaling is False:
            object.__setattr__(self, 'time_scaling', 'off')
        if self.excitation is False:
            object.__setattr__(self, 'excitation', 'off')
        super().__post_init__()
        if self.excitation_band_low_hz > self.excitation_band_high_hz:
            raise ParameterError(f'trajectory.excitation_band_low_hz = {self.excitation_band_low_hz} is invalid: '
                                 f'must be <= excitation_band_high_hz ({self.excitation_band_high_hz})')


def trajectory_constants(params: TrajectoryParams, time_stretch: float = 1.0) -> NDArray[np.float64]:
    """Constant vector of the reference kernel (slowed down `time_stretch` times)."""
    return np.array(
        [
            float(KINDS.index(params.kind)),
            params.x0_m,
            params.y0_m,
            params.amplitude_m,
            params.period_s,
            params.radius_m,
            params.speed_mps,
            params.heading_rad,
            1.0 / time_stretch,
        ]
    )


@inline_kernel  # inlined: the loop's contracted arithmetic reaches across the call (_jit.inline_kernel)
def reference(t: float, tc: np.ndarray) -> tuple[float, float, float, float, float]:
    """Reference (x, y, yaw, v, w) at time t; the eight's yaw is wrapped to (-pi, pi]."""
    scale = tc[TC_SCALE]
    x, y, yaw, v, w = _unscaled(t * scale, tc)
    return x, y, yaw, v * scale, w * scale


@inline_kernel
def _unscaled(t: float, tc: np.ndarray) -> tuple[float, float, float, float, float]:
    """Reference (x, y, yaw, v, w) at time t before time scaling."""
    kind = tc[TC_KIND]
    x0, y0 = tc[TC_X0], tc[TC_Y0]
    if kind == 0.0:
        a, f = tc[TC_A], 2.0 * math.pi / tc[TC_T]
        s1, c1 = math.sin(f * t), math.cos(f * t)
        s2, c2 = 2.0 * s1 * c1, c1 * c1 - s1 * s1  # double angle: two trig calls, not four
        dx, dy = a * f * c1, 2.0 * a * f * c2
        ddx, ddy = -a * f * f * s1, -4.0 * a * f * f * s2
        speed2 = dx * dx + dy * dy
        yaw = math.atan2(dy, dx)
        return x0 + a * s1, y0 + a * s2, yaw, math.sqrt(speed2), (dx * ddy - dy * ddx) / speed2
    speed, heading = tc[TC_SPEED], tc[TC_HEADING]
    if kind == 1.0:
        radius = tc[TC_RADIUS]
        w = speed / radius
        theta = heading + w * t
        x = x0 + radius * (math.sin(theta) - math.sin(heading))
        y = y0 - radius * (math.cos(theta) - math.cos(heading))
        return x, y, theta, speed, w
    return x0 + speed * t * math.cos(heading), y0 + speed * t * math.sin(heading), heading, speed, 0.0


@kernel
def velocities(times: np.ndarray, tc: np.ndarray) -> np.ndarray:
    """(v, w) of the reference at each of `times`: rows of `reference(t, tc)[3:]`, in one call."""
    out = np.empty((times.size, 2))
    for i in range(times.size):
        _, _, _, v, w = reference(times[i], tc)
        out[i, 0], out[i, 1] = v, w
    return out


class Trajectory:
    """Streaming reference: `at(t)` gives (x, y, yaw, v, w)."""

    def __init__(self, params: TrajectoryParams, time_stretch: float = 1.0) -> None:
        """Precompute the kernel constants; `time_stretch` > 1 slows the reference down along its path."""
        self.params = params
        self.time_stretch = time_stretch
        self.tc = trajectory_constants(params, time_stretch)

    def at(self, time_s: float) -> tuple[float, float, float, float, float]:
        """Reference pose and body velocities at `time_s`."""
        return reference(time_s, self.tc)

    def initial(self) -> tuple[float, float, float, float, float]:
        """State the robot starts in (paper: x0 = y0 = 1 m, yaw 63.43 deg, v0 = 1.4 m/s, w0 = 0)."""
        return self.at(0.0)
