"""The streaming classes the nodes use, wired as the live graph wires them, with a payload change."""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.control.controller import WheelController, initial_controller_state
from evarobot_lowlevel.estimation.estimator import Estimator
from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.dynamics import steady_state_voltages
from evarobot_lowlevel.model.params import PayloadParams
from evarobot_lowlevel.model.plant import Plant, initial_state
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.trajectory import Trajectory


@pytest.mark.parametrize('new_payload', [10.0, 3.0])
def test_payload_change_is_detected_and_tracked_within_10_s(new_payload: float) -> None:
    # The change comes at 30 s, once the 0 kg estimate has settled: the change test weighs the new
    # data against the old estimate's own uncertainty, so a change at 10 s (old estimate still +-1 kg)
    # takes ~12 s to be accepted (docs/estimator.md: payload changes).
    scenario = Scenario().with_overrides({'sim.duration_s': 50.0})
    plant_params = scenario.plant()
    traj = Trajectory(scenario.trajectory)
    x0, y0, yaw0, v0, w0 = traj.initial()
    plant = Plant(plant_params, initial_state(plant_params, x0, y0, yaw0, v0, w0))
    ctrl_params = scenario.controller_params()
    ctrl = WheelController(ctrl_params, initial_controller_state(
        ctrl_params, v0, w0, steady_state_voltages(v0, w0, plant_params.body())))
    est = Estimator(scenario.estimator, scenario.estimator_model())
    payload_at = {}
    for k in range(50_000):
        t = k * 1e-3
        if k == 30_000:
            plant.set_payload(PayloadParams(mass_kg=new_payload))
        _, _, _, v_ref, w_ref = traj.at(t)
        m = plant.meas
        est.update(m[mk.MEAS_VEL_L], m[mk.MEAS_VEL_R], m[mk.MEAS_EFF_L], m[mk.MEAS_EFF_R], v_ref, w_ref)
        if k % 1000 == 0:
            payload_at[k // 1000] = est.estimate().payload_kg
        e_r, e_l, _, _ = ctrl.step(v_ref, w_ref, m[mk.MEAS_VEL_R], m[mk.MEAS_VEL_L])
        plant.step(e_l, e_r)
    final = est.estimate()
    assert abs(payload_at[29]) < 0.5  # before the change
    assert final.changes >= 1
    assert all(abs(payload_at[s] - new_payload) < 1.0 for s in range(40, 50)), payload_at
    assert np.isfinite(final.inertia_kg_m2)


def test_no_false_change_alarms_under_constant_payload() -> None:
    from evarobot_lowlevel.sim.batch import simulate_batch

    # Seed 1 at twice the default disturbance used to raise a one-block spike near the eight's slow
    # turn (t = 7.1 s): a change must persist to count.
    scenarios = [Scenario().with_overrides({'disturbance.seed': s, 'payload.mass_kg': p})
                 for s in range(8) for p in (0.0, 10.0)]
    scenarios.append(Scenario().with_overrides({'disturbance.seed': 1, 'disturbance.std_nm': 0.1}))
    batch = simulate_batch(scenarios)
    assert [e.changes[-1] for e in batch.estimates] == [0.0] * len(scenarios)
