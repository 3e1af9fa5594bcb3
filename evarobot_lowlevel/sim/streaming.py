"""The loop of the live graph on the streaming classes, in one process, with payload changes.

Plant, WheelController, Estimator and the (time-scaled) Trajectory wired as the nodes wire them: the
controller gets estimator/inertia at the estimator's publish rate and its /diagnostics once a second,
each reaching it for the next step. Slower than `sim.run.simulate` (a Python loop), but the payload
can change during the run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.control.controller import WheelController, initial_controller_state
from evarobot_lowlevel.estimation.estimator import Estimator
from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.dynamics import steady_state_voltages
from evarobot_lowlevel.model.plant import Plant, initial_state
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.trajectory.scaling import scaled_trajectory


@dataclasses.dataclass
class StreamingRun:
    """Per step: time, position error against the reference (m), applied voltages [left, right]."""

    time_s: NDArray[np.float64]
    error_m: NDArray[np.float64]
    voltage_v: NDArray[np.float64]
    payload_used_kg: NDArray[np.float64]  # the controller's feedforward payload (nominal: 0)


def run_streaming(scenario: Scenario, payload_changes: tuple[tuple[float, float], ...] = ()) -> StreamingRun:
    """Run `scenario`; each (time s, kg) of `payload_changes` sets the payload mass at that time."""
    plant_params = scenario.plant()
    traj, _ = scaled_trajectory(scenario)
    x0, y0, yaw0, v0, w0 = traj.at(0.0)
    plant = Plant(plant_params, initial_state(plant_params, x0, y0, yaw0, v0, w0))
    ctrl_params = scenario.controller_params()
    ctrl = WheelController(ctrl_params, initial_controller_state(
        ctrl_params, v0, w0, steady_state_voltages(v0, w0, plant_params.body())))
    est = Estimator(scenario.estimator, scenario.estimator_model())
    period = scenario.sim.control_period_s
    steps = int(round(scenario.sim.duration_s / period))
    every = max(1, int(round(1.0 / (scenario.estimator.publish_rate_hz * period))))
    diag_every = max(1, int(round(1.0 / period)))
    adaptive = scenario.controller.feedforward == 'adaptive'
    changes = {int(round(t / period)): kg for t, kg in payload_changes}
    err = np.zeros(steps + 1)
    volts = np.zeros((steps + 1, 2))
    used = np.zeros(steps + 1)
    for k in range(steps + 1):
        if k in changes:
            plant.set_payload(dataclasses.replace(plant.params.payload, mass_kg=changes[k]))
        x_ref, y_ref, _, v_ref, w_ref = traj.at(k * period)
        m = plant.meas
        est.update(m[mk.MEAS_VEL_L], m[mk.MEAS_VEL_R], m[mk.MEAS_EFF_L], m[mk.MEAS_EFF_R], v_ref, w_ref)
        err[k] = np.hypot(plant.state[0] - x_ref, plant.state[1] - y_ref)
        used[k] = ctrl.model_in_use()['payload_kg']
        if k < steps:
            e_r, e_l, _, _ = ctrl.step(v_ref, w_ref, m[mk.MEAS_VEL_R], m[mk.MEAS_VEL_L])
            volts[k] = plant.step(e_l, e_r)
        if adaptive and k % every == 0:  # as estimator_node publishes, for the controller's next step
            e = est.estimate()
            ctrl.estimate(e.payload_kg, e.inertia_kg_m2, e.d_m, every * period if k > 0 else 0.0)
            if k % diag_every == 0:
                ctrl.estimate_health(e.mass_std_kg, e.inertia_std_kg_m2, e.d_std_m, e.excitation, e.changes,
                                     scenario.estimator.mode == 'paper')
    volts[-1] = volts[-2] if steps > 0 else 0.0
    return StreamingRun(time_s=np.arange(steps + 1) * period, error_m=err, voltage_v=volts, payload_used_kg=used)


def window_rms(run: StreamingRun, window_s: float) -> NDArray[np.float64]:
    """RMS of the position error over consecutive windows of `window_s`."""
    n = max(1, int(round(window_s / (run.time_s[1] - run.time_s[0])))) if len(run.time_s) > 1 else 1
    full = (len(run.error_m) - 1) // n
    return np.sqrt(np.mean(run.error_m[1 : 1 + full * n].reshape(full, n) ** 2, axis=1))
