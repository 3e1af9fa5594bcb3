"""`evarobot calibrate`: known plant values recovered from sim bags of the empty robot, the params file it
writes loads with `--params`, bad inputs are one line and exit 2, a bag without effort still calibrates
what it can and says what it cannot."""

from __future__ import annotations

from dds_domains import free_domain

import subprocess
from pathlib import Path

import pytest

from conftest import evarobot as run_evarobot
from evarobot_lowlevel.sim.output.stream import write_sim_bag_streaming
from evarobot_lowlevel.calibration.fit import calibrate_bags
from evarobot_lowlevel.calibration.electrical import ArmatureValues
from evarobot_lowlevel.calibration.gains import drive, keep_poles, model_drive
from evarobot_lowlevel.calibration.output import HEADER
from evarobot_lowlevel.commands.common import CALIBRATION_EIGHT
from evarobot_lowlevel.sim.params import Scenario, load_scenario

pytestmark = pytest.mark.timeout(300)

NOMINAL = Scenario()
M, RB = NOMINAL.motor, NOMINAL.robot
ALL = {'plant.motor.resistance_ohm': 1.25 * M.resistance_ohm,
       'plant.motor.torque_constant_nm_per_a': 0.9 * M.torque_constant_nm_per_a,
       'plant.left.wheel_radius_m': 1.02 * RB.wheel_radius_m, 'plant.right.wheel_radius_m': 0.99 * RB.wheel_radius_m,
       'plant.robot.wheel_separation_m': 1.03 * RB.wheel_separation_m,
       'plant.motor.viscous_friction_nm_s_per_rad': 2.0 * M.viscous_friction_nm_s_per_rad}
SEEDS = (7301, 7302, 7303)
EIGHT = CALIBRATION_EIGHT  # --trajectory calibrate (docs/calibration.md)


def evarobot(*args: object) -> subprocess.CompletedProcess[str]:
    """The CLI on this file's DDS domain."""
    return run_evarobot(*args, domain=free_domain(), timeout=120)


@pytest.fixture(scope='module')
def bags(tmp_path_factory) -> dict[str, Path]:
    """60 s bags of the empty robot on the calibration eight with every mismatch at once: one from `evarobot sim --set ... --bag`, two
    more seeds from the Python API it uses; and a 20 s bag without effort."""
    root = tmp_path_factory.mktemp('calibrate')
    sets = [f'--set={k}={v!r}' for k, v in ALL.items()]
    proc = evarobot('sim', '--trajectory', 'calibrate', '--seed', SEEDS[0], '--bag', root / 'cli', *sets)
    assert proc.returncode == 0, proc.stderr
    out = {'cli': root / 'cli'}
    for seed in SEEDS[1:]:
        out[f'seed{seed}'] = root / f'seed{seed}'
        write_sim_bag_streaming(out[f'seed{seed}'], NOMINAL.with_overrides({**ALL, **EIGHT, 'disturbance.seed': seed}))
    out['no_effort'] = root / 'no_effort'
    write_sim_bag_streaming(out['no_effort'], NOMINAL.with_overrides(
        {**ALL, **EIGHT, 'disturbance.seed': SEEDS[0], 'joint_states.effort': False, 'sim.duration_s': 20.0}))
    return out


def _truth() -> dict[str, tuple[float, float]]:
    sc = NOMINAL.with_overrides(ALL)
    right, left = sc.plant().wheels()
    sep = sc.mismatch().separation_m(sc.robot)
    return {'R': (left.resistance_ohm, right.resistance_ohm), 'emf': (left.emf_per_rad_s, right.emf_per_rad_s),
            'scale': (left.torque_per_a, right.torque_per_a), 'viscous': (left.wheel_viscous, right.wheel_viscous),
            'radius': (left.radius_m, right.radius_m), 'sep': (sep, sep)}


def _true_gains() -> dict[str, float]:
    """The gains that keep the model's wheel-loop poles on the plant's true wheels (left, right)."""
    sc = NOMINAL.with_overrides(ALL)
    right, left = sc.plant().wheels()
    pi, model = NOMINAL.controller, model_drive(NOMINAL)
    out = {}
    for side, w in (('left', left), ('right', right)):
        truth = drive(w.torque_per_a, ArmatureValues(w.resistance_ohm, w.emf_per_rad_s, w.inductance_h), w.wheel_viscous)
        kp, ki = keep_poles(getattr(pi, f'kp_{side}_v_s_per_rad'), getattr(pi, f'ki_{side}_v_per_rad'), model, truth)
        out[f'kp_{side}_v_s_per_rad'], out[f'ki_{side}_v_per_rad'] = kp, ki
    return out


def _assert_gains(sc: Scenario, bound: float) -> None:
    """The loaded params' PI gains are within `bound` (share) of _true_gains and far from the nominal ones."""
    for key, want in _true_gains().items():
        got = getattr(sc.controller, key)
        assert abs(got / want - 1.0) <= bound, (key, got, want)
        assert got > 1.3 * getattr(NOMINAL.controller, key), (key, got)  # torque per volt 0.72x


@pytest.mark.parametrize('name', ['cli', *(f'seed{s}' for s in SEEDS[1:])])
def test_calibration_recovers_the_plant(bags: dict[str, Path], name: str) -> None:
    cal = calibrate_bags([str(bags[name])], NOMINAL, '/ground_truth')
    arm, tq, geo = cal.armature, cal.torque, cal.geometry.value
    got = {'R': [a.value.resistance_ohm for a in arm], 'emf': [a.value.emf_v_s_per_rad for a in arm],
           'scale': [t.value.scale for t in tq], 'viscous': [t.value.viscous_nm_s_per_rad for t in tq],
           'radius': [geo.radius_left_m, geo.radius_right_m], 'sep': [geo.separation_m] * 2}
    targets = {'R': 0.02, 'emf': 0.02, 'scale': 0.02, 'viscous': 0.20, 'radius': 0.002, 'sep': 0.005}
    for key, truth in _truth().items():
        for g, t in zip(got[key], truth):
            assert abs(g / t - 1.0) <= targets[key], (key, g, t)
    assert cal.seconds > 0.0  # its speed target (5 s for a 60 s bag) is bench_calibrate's, not a timed test


def test_params_file_loads_and_sim_runs_with_it(bags: dict[str, Path], tmp_path: Path) -> None:
    out, fig = tmp_path / 'calibrated.yaml', tmp_path / 'residuals.png'
    proc = evarobot('calibrate', bags['cli'], '--out', out, '--reference-topic', '/ground_truth', '--figure', fig)
    assert proc.returncode == 0, proc.stderr
    assert 'resistance_ohm' in proc.stdout and 'residual RMS before -> after' in proc.stdout
    assert out.read_text().startswith(HEADER) and fig.read_bytes().startswith(b'\x89PNG')
    sc = load_scenario(out)
    truth = _truth()
    assert abs(sc.motor.resistance_ohm / (sum(truth['R']) / 2) - 1) < 0.02
    assert abs(sc.motor.torque_constant_nm_per_a * sc.motor.gear_ratio / (sum(truth['scale']) / 2) - 1) < 0.02
    assert abs(sc.robot.wheel_separation_m / truth['sep'][0] - 1) < 0.005
    assert abs(sc.robot.wheel_radius_m / (sum(truth['radius']) / 2) - 1) < 0.002
    text = out.read_text()
    assert 'left_wheel_radius_multiplier:' in text and 'right_wheel_radius_multiplier:' in text
    radii = (sc.robot.wheel_radius_m * sc.robot.left_wheel_radius_multiplier,
             sc.robot.wheel_radius_m * sc.robot.right_wheel_radius_multiplier)
    for got, want in zip(radii, truth['radius']):  # each wheel's own radius, the plant's left +2 %, right -1 %
        assert abs(got / want - 1) < 0.002, (radii, truth['radius'])
    right, left = sc.plant().wheels()  # loaded without plant.*: the simulated robot has the calibrated wheels
    assert (left.radius_m, right.radius_m) == radii
    assert 'PI gains keeping the model' in proc.stdout and 'controller:' in text
    _assert_gains(sc, 0.02)
    run = evarobot('sim', '--params', out, '--duration', 1)
    assert run.returncode == 0, run.stderr
    again = evarobot('calibrate', bags['cli'], '--out', out, '--figure', fig)  # ours: refused without --overwrite
    assert again.returncode == 2 and 'exists already' in again.stderr
    again = evarobot('calibrate', bags['cli'], '--out', out, '--figure', fig, '--overwrite')
    assert again.returncode == 0, again.stderr
    assert 'robot:' not in out.read_text()  # without --reference-topic: no geometry, the model's is kept


def _one_line_error(proc: subprocess.CompletedProcess[str], *words: str) -> None:
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_bad_inputs_are_one_line_and_exit_2(bags: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / 'c.yaml'
    _one_line_error(evarobot('calibrate', tmp_path / 'nothing', '--out', out), 'no such file')
    _one_line_error(evarobot('calibrate', bags['cli'], '--out', bags['cli'] / 'c.yaml'), 'inside')
    _one_line_error(evarobot('calibrate', bags['cli'], '--out', out, '--reference-topic', '/mocap'), '/mocap')
    _one_line_error(evarobot('calibrate', bags['cli'], '--out', out, '--reference-topic', '/cmd_vel'), 'type')
    _one_line_error(evarobot('calibrate', bags['cli'], '--out', out, '--figure', out), '--figure')
    _one_line_error(evarobot('calibrate', bags['cli'], '--out', out, '--payload', 'nan'), '--payload')
    foreign = tmp_path / 'mine.yaml'
    foreign.write_text('/**:\n  ros__parameters: {}\n')
    _one_line_error(evarobot('calibrate', bags['cli'], '--out', foreign, '--overwrite'), 'not made by evarobot')
    assert foreign.read_text() == '/**:\n  ros__parameters: {}\n'
    _one_line_error(evarobot('calibrate', bags['cli'], '--out', foreign, '--params', foreign, '--overwrite'),
                    'input')
    rest = tmp_path / 'rest'
    assert evarobot('sim', '--trajectory', 'none', '--duration', 2, '--bag', rest).returncode == 0
    _one_line_error(evarobot('calibrate', rest, '--out', out), 'hardly turn')
    not_a_bag = tmp_path / 'folder'
    not_a_bag.mkdir()
    _one_line_error(evarobot('calibrate', not_a_bag, '--out', out), 'metadata.yaml')
    assert not out.exists()


def test_bag_without_effort_fits_what_it_can(bags: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / 'c.yaml'
    proc = evarobot('calibrate', bags['no_effort'], '--out', out, '--reference-topic', '/ground_truth')
    assert proc.returncode == 0, proc.stderr
    assert 'not identifiable' in proc.stdout and 'heavier robot' in proc.stdout
    assert 'torque_per_volt' in proc.stdout
    sc = load_scenario(out)
    assert sc.motor == NOMINAL.motor  # no motor.* without current
    _assert_gains(sc, 0.03)  # from s / R_a and the total damping, which need no current
    assert abs(sc.robot.wheel_separation_m / (1.03 * RB.wheel_separation_m) - 1) < 0.005
    cal = calibrate_bags([str(bags['no_effort'])], NOMINAL, '/ground_truth')
    assert cal.armature is None and all(t.per_volt for t in cal.torque)
    sc = NOMINAL.with_overrides(ALL)
    right, left = sc.plant().wheels()
    for fit, wheel in zip(cal.torque, (left, right)):  # what can be fitted: s / R_a and s eta K_b / R_a + b
        assert abs(fit.value.scale / (wheel.torque_per_a / wheel.resistance_ohm) - 1) < 0.02
        damping = wheel.torque_per_a * wheel.emf_per_rad_s / wheel.resistance_ohm + wheel.wheel_viscous
        assert abs(fit.value.viscous_nm_s_per_rad / damping - 1) < 0.05
    proc = evarobot('calibrate', bags['no_effort'], '--out', tmp_path / 'd.yaml')  # no current, no reference
    assert proc.returncode == 0, proc.stderr
    assert 'pose reference' in proc.stdout
