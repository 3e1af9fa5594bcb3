"""Plant: accuracy against a high-accuracy ODE solution, mass properties, driver, disturbance, encoders."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from evarobot_lowlevel.model import kernels as k
from evarobot_lowlevel.model.disturbance import DisturbanceSource
from evarobot_lowlevel.model.dynamics import I_L, I_R, V, W, derivatives, steady_state_voltages
from evarobot_lowlevel.model.params import (
    DisturbanceParams,
    EncoderParams,
    MotorParams,
    PayloadParams,
    RobotParams,
    mass_properties,
)
from evarobot_lowlevel.model.plant import Plant, PlantParams, initial_state

STEPS = [(6.0, 6.0), (8.0, 4.0), (2.0, 9.0), (-3.0, 5.0), (10.0, 10.0), (0.0, 0.0), (5.0, -5.0),
         (12.0, 11.0), (4.0, 4.0), (7.0, 2.0)]  # (right, left) V, 0.5 s each


@pytest.mark.parametrize('payload_kg', [0.0, 10.0])
def test_open_loop_voltage_steps_match_solve_ivp(payload_kg: float) -> None:
    params = PlantParams(payload=PayloadParams(mass_kg=payload_kg), disturbance=DisturbanceParams(std_nm=0.0))
    x0 = initial_state(params, 1.0, 1.0, 1.1, 0.5, 0.2)
    plant = Plant(params, x0)
    n = 5000
    ours = np.zeros((n + 1, 9))
    ours[0] = x0
    for i in range(n):
        right, left = STEPS[i // 500]
        plant.step(left, right)
        ours[i + 1] = plant.state
    ref = np.zeros_like(ours)
    ref[0] = x0
    state = x0.copy()
    body = params.body()
    for seg, (right, left) in enumerate(STEPS):
        times = np.arange(seg * 500, seg * 500 + 501) * 1e-3
        sol = solve_ivp(lambda t, y: derivatives(y, (right, left), (0.0, 0.0), body), (times[0], times[-1]),
                        state, t_eval=times, rtol=1e-9, atol=1e-12, method='LSODA')
        ref[seg * 500 : seg * 500 + 501] = sol.y.T
        state = sol.y[:, -1]
    for idx in (V, W, I_R, I_L):
        err = np.max(np.abs(ours[:, idx] - ref[:, idx])) / np.max(np.abs(ref[:, idx]))
        assert err < 1e-3, (idx, err)


def test_steady_state_is_an_equilibrium() -> None:
    params = PlantParams(payload=PayloadParams(mass_kg=10.0), disturbance=DisturbanceParams(std_nm=0.0))
    v, w = 1.2, 0.4
    plant = Plant(params, initial_state(params, 0.0, 0.0, 0.0, v, w))
    e_r, e_l = steady_state_voltages(v, w, params.body())
    for _ in range(2000):
        plant.step(e_l, e_r)
    assert plant.state[3] == pytest.approx(v, abs=1e-6)
    assert plant.state[4] == pytest.approx(w, abs=1e-6)


def test_mass_properties_follow_notes() -> None:
    robot = RobotParams()
    props = mass_properties(robot, PayloadParams(mass_kg=10.0, com_x_m=-0.05, inertia_kg_m2=0.1))
    assert props.mass_kg == pytest.approx(23.402)
    assert props.d_m == pytest.approx(10.0 * 0.05 / 23.402)  # G behind P: d > 0
    assert props.inertia_p_kg_m2 == pytest.approx(0.29172 + 0.1 + 10.0 * 0.05**2)


def test_voltage_is_clamped_and_nonfinite_gives_zero() -> None:
    pc = Plant(PlantParams(), initial_state(PlantParams(), 0, 0, 0, 0, 0)).pc
    assert k.applied_voltage(30.0, 0.0, pc) == 12.0
    assert k.applied_voltage(-30.0, 0.0, pc) == -12.0
    assert k.applied_voltage(math.nan, 0.0, pc) == 0.0
    assert k.applied_voltage(math.inf, 0.0, pc) == 0.0


def test_current_limit_holds_current() -> None:
    params = PlantParams(motor=MotorParams(current_limit_a=5.0), disturbance=DisturbanceParams(std_nm=0.0))
    plant = Plant(params, initial_state(params, 0, 0, 0, 0, 0))
    peak = 0.0
    for _ in range(500):
        plant.step(12.0, 12.0)
        peak = max(peak, abs(plant.state[5]), abs(plant.state[6]))
    assert peak <= 5.0 * 1.02
    unlimited = Plant(PlantParams(disturbance=DisturbanceParams(std_nm=0.0)), initial_state(params, 0, 0, 0, 0, 0))
    unlimited.step(12.0, 12.0)
    unlimited.step(12.0, 12.0)
    assert abs(unlimited.state[5]) > 5.0


def test_disturbance_is_held_seeded_independent_and_has_simulink_variance() -> None:
    src = DisturbanceSource(DisturbanceParams(std_nm=0.0, noise_power_nm2_s=2.5e-5, sample_time_s=0.01, seed=3))
    assert src.std_nm == pytest.approx(math.sqrt(2.5e-5 / 0.01))
    assert src.at(0.0) == src.at(0.0099)
    assert src.at(0.0) != src.at(0.0101)
    samples = DisturbanceSource(DisturbanceParams(std_nm=0.05, seed=3)).samples(20000)
    assert samples.std(axis=0) == pytest.approx([0.05, 0.05], rel=0.03)
    assert abs(np.corrcoef(samples.T)[0, 1]) < 0.03
    # Lazy drawing in blocks gives the same sequence as one long draw.
    lazy = DisturbanceSource(DisturbanceParams(std_nm=0.05, seed=3))
    assert lazy.at(5.0) == tuple(samples[500])
    other = DisturbanceSource(DisturbanceParams(std_nm=0.05, seed=4)).samples(10)
    assert not np.allclose(other, samples[:10])


def test_encoder_quantises_and_differences() -> None:
    params = PlantParams(encoder=EncoderParams(counts_per_rev=2464), disturbance=DisturbanceParams(std_nm=0.0))
    plant = Plant(params, initial_state(params, 0, 0, 0, 1.0, 0.0))
    step = 2 * math.pi / 2464
    for _ in range(50):
        plant.step(*steady_state_voltages(1.0, 0.0, params.body())[::-1])
        pos = plant.meas[k.MEAS_POS_L]
        assert pos / step == pytest.approx(round(pos / step), abs=1e-9)
    # Velocity from count differences averages to the true wheel speed.
    assert plant.meas[k.MEAS_POS_R] / (50 * 1e-3) == pytest.approx(1.0 / 0.086, rel=0.01)
