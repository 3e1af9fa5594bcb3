"""`evarobot calibrate` on a bag that `evarobot run` recorded (the live graph; its /wheel_voltage is timed at
the end of the period it was applied over): a hot motor's R_a and the model's K_b, torque scale and
geometry come back within the issue's targets, and `evarobot sim` loads the params file."""

from __future__ import annotations

from dds_domains import free_domain

import subprocess
import sys
from pathlib import Path

import pytest

from evarobot_lowlevel.calibration.gains import keep_poles, model_drive
from evarobot_lowlevel.sim.params import Scenario, load_scenario

from test_nodes_harness import dds_env

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']
NOMINAL = Scenario()
R_HOT = 1.25 * NOMINAL.motor.resistance_ohm


@pytest.mark.timeout(600)
def test_calibrate_a_live_bag(tmp_path: Path) -> None:
    live, out = tmp_path / 'live', tmp_path / 'calibrated.yaml'
    run = subprocess.run([*EVAROBOT, 'run', '--trajectory', 'calibrate', '--duration', '20', '--seed', '12', '--quiet',
                          '--set', f'plant.motor.resistance_ohm={R_HOT!r}', '--bag', str(live)],
                         env=dds_env(free_domain()), capture_output=True, text=True, timeout=400)
    assert run.returncode == 0, run.stderr
    cal = subprocess.run([*EVAROBOT, 'calibrate', str(live), '--out', str(out), '--reference-topic', '/ground_truth'],
                         env=dds_env(free_domain()), capture_output=True, text=True, timeout=120)
    assert cal.returncode == 0, cal.stderr
    assert 'taken one sample later' in cal.stdout, cal.stdout
    sc = load_scenario(out)
    motor, robot = sc.motor, sc.robot
    assert abs(motor.resistance_ohm / R_HOT - 1) < 0.02
    assert abs(motor.back_emf_constant_v_s_per_rad / NOMINAL.motor.back_emf_constant_v_s_per_rad - 1) < 0.02
    assert abs(motor.torque_constant_nm_per_a / NOMINAL.motor.torque_constant_nm_per_a - 1) < 0.02
    assert abs(motor.viscous_friction_nm_s_per_rad / NOMINAL.motor.viscous_friction_nm_s_per_rad - 1) < 0.2
    assert abs(robot.wheel_radius_m / NOMINAL.robot.wheel_radius_m - 1) < 0.002
    assert abs(robot.wheel_separation_m / NOMINAL.robot.wheel_separation_m - 1) < 0.005
    hot = NOMINAL.with_overrides({'motor.resistance_ohm': R_HOT})  # the PI gains re-derived for the hot motor
    kp, ki = keep_poles(NOMINAL.controller.kp_left_v_s_per_rad, NOMINAL.controller.ki_left_v_per_rad,
                        model_drive(NOMINAL), model_drive(hot))
    for side in ('left', 'right'):
        assert abs(getattr(sc.controller, f'kp_{side}_v_s_per_rad') / kp - 1) < 0.02, (sc.controller, kp)
        assert abs(getattr(sc.controller, f'ki_{side}_v_per_rad') / ki - 1) < 0.02, (sc.controller, ki)
    assert ki > 1.2 * NOMINAL.controller.ki_left_v_per_rad
    sim = subprocess.run([*EVAROBOT, 'sim', '--params', str(out), '--duration', '1'], env=dds_env(free_domain()),
                         capture_output=True, text=True, timeout=120)
    assert sim.returncode == 0, sim.stderr
