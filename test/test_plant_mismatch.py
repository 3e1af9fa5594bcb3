"""A simulated robot that is not the model: `plant.*` changes the plant only, in sim, batch, the CLI and the
plant node; unset, the plant is the model bit for bit; effort is the model's K_t times the plant's current;
a warming winding settles where its formula says."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import PYTHON, ROOT
from evarobot_lowlevel.bag.metadata import plant_of_bag
from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.plant import Plant, initial_state
from evarobot_lowlevel.model.plant_params import PLANT_SECTIONS
from evarobot_lowlevel.sim.batch import simulate_batch
from evarobot_lowlevel.sim.params import Scenario, default_params_file, load_scenario
from evarobot_lowlevel.sim.run import simulate

SHORT = Scenario().with_overrides({'sim.duration_s': 1.0, 'encoder.counts_per_rev': 2464})
R_HOT = {'plant.motor.resistance_ohm': 1.25 * SHORT.motor.resistance_ohm}


def _explicit_defaults() -> dict[str, object]:
    """Every plant.* parameter written out at its default (an 'empty' plant section in a params file)."""
    flat: dict[str, object] = {}
    for cls in PLANT_SECTIONS.values():
        flat.update(cls().to_flat())
    return flat


def _arrays(log) -> dict[str, np.ndarray]:
    est = log.estimates
    return {'true_state': log.true_state, 'joint_states': log.joint_states, 'effort': log.joint_effort_nm,
            'odom': log.odom, 'voltage': log.voltage_v, 'payload': est.payload_kg, 'mass_std': est.mass_std_kg,
            'inertia': est.inertia_kg_m2, 'd': est.d_m}


@pytest.mark.timeout(120)
@pytest.mark.parametrize('effort', [True, False])
def test_empty_plant_section_reproduces_the_run_exactly(effort: bool) -> None:
    sc = SHORT.with_overrides({'joint_states.effort': effort, 'joint_states.rate_hz': 100.0})
    explicit = sc.with_overrides(_explicit_defaults())
    assert explicit == sc and sc.plant().nominal
    a, b = _arrays(simulate(sc)), _arrays(simulate(explicit))
    for name in a:
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    assert load_scenario(default_params_file()).mismatch() == sc.mismatch()  # the shipped YAML: no mismatch


@pytest.mark.timeout(60)
def test_general_path_with_the_models_values_is_the_nominal_plant() -> None:
    """A plant section that restates the model takes the general (4-state) path: same plant to round-off."""
    sc = SHORT.with_overrides({'plant.left.wheel_radius_m': SHORT.robot.wheel_radius_m,
                               'plant.motor.coulomb_friction_nm': 0.0})
    general, nominal = sc.plant(), SHORT.plant()
    assert not general.nominal and nominal.nominal
    x0 = initial_state(nominal, 1.0, 1.0, 1.1, 0.9, 0.3)
    xg = initial_state(general, 1.0, 1.0, 1.1, 0.9, 0.3)
    assert np.allclose(x0, xg[:9], rtol=1e-12, atol=1e-12)
    a, b = Plant(nominal, x0), Plant(general, xg)
    for i in range(3000):
        volts = (5.0 + 3.0 * math.sin(i / 90.0), 6.0 + 2.0 * math.cos(i / 70.0))
        a.step(*volts)
        b.step(*volts)
    assert np.allclose(a.state, b.state[:9], rtol=1e-9, atol=1e-9)
    assert np.allclose(a.meas, b.meas, rtol=1e-9, atol=1e-9)


@pytest.mark.timeout(120)
def test_overrides_change_the_plant_only() -> None:
    sc = SHORT.with_overrides({**R_HOT, 'plant.left.wheel_radius_m': 0.0877, 'plant.right.torque_constant_nm_per_a':
                               0.9 * SHORT.motor.torque_constant_nm_per_a, 'plant.robot.wheel_separation_m': 0.327})
    # What the controller, feedforward and estimator know is the model's.
    assert sc.estimator_model() == SHORT.estimator_model()
    assert sc.controller_params() == SHORT.controller_params()
    assert sc.plant().body() == SHORT.plant().body()
    right, left = sc.plant().wheels()
    assert (left.radius_m, right.radius_m) == (0.0877, SHORT.robot.wheel_radius_m)
    assert left.resistance_ohm == right.resistance_ohm == R_HOT['plant.motor.resistance_ohm']
    assert right.torque_constant_nm_per_a == pytest.approx(0.9 * 0.018349)
    assert left.torque_constant_nm_per_a == SHORT.motor.torque_constant_nm_per_a
    nominal, changed = simulate(SHORT), simulate(sc)
    assert not np.array_equal(nominal.true_state, changed.true_state)
    # Odometry integrates the encoders with the MODEL's radius: the left wheel's 2 % are not seen.
    true_step = np.hypot(*np.diff(changed.true_state[:, :2], axis=0).T).sum()
    odom_step = np.hypot(*np.diff(changed.odom[:, :2], axis=0).T).sum()
    expected = 2.0 / (1.0 + 0.0877 / 0.086)  # mean of the two radii over the model's
    assert odom_step / true_step == pytest.approx(expected, rel=2e-3)
    assert plant_truth_has(sc, 'plant_truth.left.radius_m', 0.0877)


def plant_truth_has(sc: Scenario, name: str, value: float) -> bool:
    """The scenario's recorded truth holds `name` = `value`."""
    return sc.plant_truth()[name] == pytest.approx(value)


@pytest.mark.timeout(120)
def test_batch_runs_mismatched_robots_as_single_runs() -> None:
    scenarios = [SHORT.with_overrides({'disturbance.seed': 3}),
                 SHORT.with_overrides({**R_HOT, 'disturbance.seed': 4, 'plant.thermal.time_constant_s': 20.0}),
                 SHORT.with_overrides({'plant.right.wheel_radius_m': 0.085, 'disturbance.seed': 5,
                                       'plant.current_sensor.noise_std_a': 0.05})]
    batch = simulate_batch(scenarios, log_rate_hz=50.0)
    for i, sc in enumerate(scenarios):
        single = simulate(sc)
        assert np.allclose(batch.estimates[i].payload_kg, single.estimates.payload_kg, rtol=1e-12, atol=1e-12)
    assert not np.allclose(batch.estimates[0].payload_kg, batch.estimates[1].payload_kg)


def test_bad_plant_values_are_refused() -> None:
    with pytest.raises(ParameterError, match=r'plant.left.resistance_ohm = -0.5 is invalid: must be -1 \(inherit\)'):
        Scenario().with_overrides({'plant.left.resistance_ohm': -0.5})
    with pytest.raises(ParameterError, match='plant.motor.gear_efficiency = 1.5 is invalid'):
        Scenario().with_overrides({'plant.motor.gear_efficiency': 1.5})
    with pytest.raises(ParameterError, match="unknown parameter 'plant.left.bogus'"):
        Scenario.from_flat({'plant.left.bogus': 1.0})


@pytest.mark.timeout(60)
def test_effort_is_the_models_torque_constant_times_the_measured_current() -> None:
    sc = SHORT.with_overrides({'plant.motor.torque_constant_nm_per_a': 0.9 * SHORT.motor.torque_constant_nm_per_a,
                               'plant.motor.gear_efficiency': 0.95})
    params = sc.plant()
    plant = Plant(params, initial_state(params, 0.0, 0.0, 0.0, 1.0, 0.2))
    model_k = SHORT.motor.gear_ratio * SHORT.motor.torque_constant_nm_per_a
    for _ in range(200):
        plant.step(6.0, 7.0)
        assert plant.meas[mk.MEAS_EFF_L] == model_k * plant.state[6]
        assert plant.meas[mk.MEAS_EFF_R] == model_k * plant.state[5]
    right, _ = params.wheels()
    assert right.torque_per_a == pytest.approx(0.95 * 0.9 * model_k)  # the wheel's true torque is less
    # Current sensor: offset and noise on the current, seeded (same run, same noise), effort still x model K_t.
    noisy = sc.with_overrides({'plant.current_sensor.offset_a': 0.2, 'plant.current_sensor.noise_std_a': 0.1})

    def errors(scenario: Scenario) -> np.ndarray:
        p = Plant(scenario.plant(), initial_state(scenario.plant(), 0.0, 0.0, 0.0, 1.0, 0.2))
        out = []
        for _ in range(4000):
            p.step(6.0, 7.0)
            out.append(p.meas[[mk.MEAS_EFF_L, mk.MEAS_EFF_R]] / model_k - p.state[[6, 5]])
        return np.array(out)

    e1, e2 = errors(noisy), errors(noisy)
    assert np.array_equal(e1, e2)
    assert e1.mean(axis=0) == pytest.approx([0.2, 0.2], abs=0.01)
    assert e1.std(axis=0) == pytest.approx([0.1, 0.1], rel=0.05)
    assert abs(np.corrcoef(e1[:, 0], e1[:, 1])[0, 1]) < 0.05  # independent wheels
    assert abs(np.corrcoef(e1[1:, 0], e1[:-1, 0])[0, 1]) < 0.05  # white
    other_seed = errors(noisy.with_overrides({'disturbance.seed': 1}))
    assert not np.allclose(other_seed, e1)


@pytest.mark.timeout(60)
def test_thermal_steady_state_equals_its_formula() -> None:
    """Constant voltages until everything settles: the winding's rise is R_th R_a i^2 / (1 - alpha R_th R_a i^2)."""
    sc = SHORT.with_overrides({'plant.thermal.time_constant_s': 0.5, 'plant.thermal.thermal_resistance_k_per_w': 40.0,
                               'disturbance.std_nm': 0.0})
    params = sc.plant()
    plant = Plant(params, initial_state(params, 0.0, 0.0, 0.0, 0.0, 0.0))
    rise = []
    for _ in range(25000):
        plant.step(4.0, 2.0)  # a turn: both currents steady and different
        rise.append(plant.state[mk.ST_TEMP_R])
    r0 = sc.motor.resistance_ohm
    for temp, current in ((mk.ST_TEMP_R, plant.state[5]), (mk.ST_TEMP_L, plant.state[6])):
        expected = sc.mismatch().steady_rise_k(current, r0)
        assert expected > 1.0
        assert plant.state[temp] == pytest.approx(expected, rel=1e-6)
    assert 0.0 < rise[0] < rise[200]  # it warms from ambient (the start-up current most)
    # The hot winding's resistance is in the plant: a hot start draws less current at the same voltages.
    hot = sc.with_overrides({'plant.thermal.initial_rise_k': 60.0, 'plant.thermal.time_constant_s': 1e4})
    p_hot = Plant(hot.plant(), initial_state(hot.plant(), 0.0, 0.0, 0.0, 0.0, 0.0))
    p_cold = Plant(params, initial_state(params, 0.0, 0.0, 0.0, 0.0, 0.0))
    for _ in range(3):
        p_hot.step(4.0, 4.0)
        p_cold.step(4.0, 4.0)
    ratio = p_cold.state[5] / p_hot.state[5]
    assert 1.05 < ratio < 1.0 + 0.0039 * 60.0 + 0.01


@pytest.mark.timeout(60)
def test_warming_motor_drifts_over_a_long_run() -> None:
    """The same scenario with a warming winding: no difference at first, a growing one later."""
    base = Scenario().with_overrides({'sim.duration_s': 20.0, 'payload.mass_kg': 10.0})
    warm = base.with_overrides({'plant.thermal.time_constant_s': 5.0, 'plant.thermal.thermal_resistance_k_per_w': 30.0,
                                'joint_states.effort': False})
    cold = simulate(base.with_overrides({'joint_states.effort': False}))
    hot = simulate(warm)
    t = hot.estimates.time_s
    drift = hot.estimates.payload_kg - cold.estimates.payload_kg
    assert abs(drift[np.searchsorted(t, 0.2)]) < 0.05
    assert drift[-1] > 0.3  # without effort, R up looks like a heavier robot


@pytest.mark.timeout(120)
def test_cli_sim_set_plant_records_the_truth_in_the_bag(cli_env: dict[str, str], tmp_path: Path) -> None:
    bag = tmp_path / 'run'
    out = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'sim', '--duration', '0.5', '--json', '--bag', str(bag),
                          '--set', 'plant.left.resistance_ohm=0.78', '--set', 'plant.robot.wheel_separation_m=0.33'],
                         capture_output=True, text=True, env=cli_env, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    recorded = plant_of_bag(bag)
    assert recorded is not None
    assert recorded['parameters']['plant.left.resistance_ohm'] == 0.78
    assert recorded['truth']['plant_truth.left.resistance_ohm'] == 0.78
    assert recorded['truth']['plant_truth.right.resistance_ohm'] == Scenario().motor.resistance_ohm
    assert recorded['truth']['plant_truth.wheel_separation_m'] == 0.33
    bad = subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'sim', '--duration', '0.1',
                          '--set', 'plant.left.resistance_ohm=-3'], capture_output=True, text=True, env=cli_env,
                         timeout=120, cwd=ROOT)
    assert bad.returncode == 2
    assert 'plant.left.resistance_ohm = -3' in bad.stderr and 'Traceback' not in bad.stderr


@pytest.mark.timeout(60)
def test_plant_node_steps_the_mismatched_plant(tmp_path: Path) -> None:
    """The probe plays the controller with fixed voltages: the node's joint_states are an offline Plant's with
    the same plant.* parameters, step for step, and not the nominal plant's."""
    pytest.importorskip('rclpy')
    from dds_domains import free_domain
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import STEP_QOS
    from evarobot_lowlevel.nodes.warm import plant_start_state, start_reference
    from test_nodes_harness import Nodes, Probe

    overrides = {'plant.left.wheel_radius_m': 0.0877, 'plant.motor.torque_constant_nm_per_a': 0.0165,
                 'plant.current_sensor.offset_a': 0.1}
    sc = Scenario().with_overrides({'sim.duration_s': 0.2, **overrides})
    steps = 200
    nodes, probe = Nodes(domain := free_domain(), tmp_path), Probe(domain)
    try:
        got: list[list[float]] = []
        pub = probe.node.create_publisher(Float64MultiArray, 'wheel_voltage_cmd', STEP_QOS)

        def on_js(msg: JointState) -> None:
            got.append([*msg.position, *msg.velocity, *msg.effort])
            pub.publish(messages.voltage_cmd_message(Float64MultiArray, MultiArrayDimension, 3.0, 3.0,
                                                     messages.ns_of(msg.header.stamp)))

        probe.node.create_subscription(JointState, 'joint_states', on_js, STEP_QOS)
        nodes.start('plant_node', {'sim.duration_s': 0.2, 'use_sim_time': True, 'wait_for_subscribers': 1,
                                   'lockstep_timeout_s': 2.0, 'command_publisher': 'probe', **overrides})
        assert probe.spin_until(lambda: len(got) >= steps + 1, 40), (len(got), nodes.log('plant_node'))
    finally:
        nodes.stop()
        probe.close()

    def offline(scenario: Scenario) -> np.ndarray:
        plant = Plant(scenario.plant(), plant_start_state(scenario, start_reference(scenario)))
        rows = [plant.meas.copy()]
        for _ in range(steps):
            plant.step(3.0, 3.0)
            rows.append(plant.meas.copy())
        return np.array(rows)[:, [mk.MEAS_POS_L, mk.MEAS_POS_R, mk.MEAS_VEL_L, mk.MEAS_VEL_R, mk.MEAS_EFF_L,
                                  mk.MEAS_EFF_R]]

    live = np.array(got[: steps + 1])
    assert np.array_equal(live, offline(sc))
    nominal = offline(Scenario().with_overrides({"sim.duration_s": 0.2}))
    assert not np.allclose(live[-1], nominal[-1], rtol=1e-3)


@pytest.mark.timeout(60)
def test_recorder_custom_data_parameter_is_checked() -> None:
    from evarobot_lowlevel.nodes.recorder_node import _custom_data

    assert _custom_data('') == {}
    assert _custom_data(json.dumps({'a': 'b'})) == {'a': 'b'}
    with pytest.raises(ParameterError, match='custom_data'):
        _custom_data('[1, 2]')


@pytest.mark.timeout(120)
def test_evarobot_run_records_the_plant_truth(tmp_path: Path) -> None:
    """The live graph: the recorder writes the plant section and its truth into the bag's metadata."""
    pytest.importorskip('rclpy')
    from conftest import evarobot
    from dds_domains import free_domain

    bag = tmp_path / 'live'
    res = evarobot('run', '--duration', '0.3', '--bag', bag, '--json', '--set', 'plant.right.wheel_radius_m=0.085',
                   '--set', 'plant.thermal.time_constant_s=30', domain=free_domain())
    assert res.returncode == 0, res.stderr[-2000:]
    recorded = plant_of_bag(bag)
    assert recorded is not None, (bag / 'metadata.yaml').read_text()
    assert recorded['parameters']['plant.right.wheel_radius_m'] == 0.085
    assert recorded['truth']['plant_truth.right.radius_m'] == 0.085
    assert recorded['truth']['plant_truth.left.radius_m'] == Scenario().robot.wheel_radius_m
    assert recorded['truth']['plant_truth.thermal.time_constant_s'] == 30.0
