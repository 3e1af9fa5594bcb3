"""The model check (model_check/): the armature fit on synthetic data, the flag in `evarobot sim` and in
`evarobot estimate` of a bag."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from evarobot_lowlevel.model_check.check import FLAGGED_STD_MARGIN, REL_TOL, Z_FLAG, ModelArmature
from evarobot_lowlevel.model_check.signals import ArmatureRows, check_rows

R_OHM, EMF, L_H, H_S = 0.621532, 14 * 0.018344, 0.72e-3, 1e-3
MODEL = ModelArmature(R_OHM, EMF)


def synthetic(resistance_ohm: float, emf: float, noise_v: float, seed: int, n: int = 20000) -> ArmatureRows:
    """Both wheels' exact zero-order-hold armature response to random voltages at a slowly varying speed,
    with white noise on the recorded voltage."""
    rng = np.random.default_rng(seed)
    a = math.exp(-resistance_ohm * H_S / L_H)
    beta = (1.0 - a) / resistance_ohm
    volt = rng.uniform(-6.0, 6.0, (n, 2))
    speed = 20.0 * np.sin(np.linspace(0.0, 12.0, n))[:, None] + rng.normal(0.0, 1.0, (n, 2))
    cur = np.zeros((n + 1, 2))
    for j in range(n):
        cur[j + 1] = a * cur[j] + beta * (volt[j] - emf * speed[j])
    return ArmatureRows(np.arange(n) * H_S, cur[1:], cur[:-1], speed, volt + rng.normal(0.0, noise_v, (n, 2)))


@pytest.mark.timeout(30)
def test_a_known_resistance_error_is_found_to_its_size_and_nominal_data_is_not_flagged() -> None:
    """R_a +24 % on both wheels: flagged, each wheel's R_a within 3 std of +24 % and K_b not flagged; the
    nominal motor with the same noise: not flagged, every |z| below the threshold on 5 seeds."""
    hot = check_rows(synthetic(1.24 * R_OHM, EMF, 0.05, 1), MODEL)
    assert hot.flagged, hot.message
    for p in hot.parameters:
        if p.parameter == 'R_a':
            assert p.flagged and abs(p.relative - 0.24) < 3 * p.relative_std + 1e-3, p
        else:
            assert not p.flagged and abs(p.relative) < 0.01, p
    assert 'armature equation' in hot.message and 'R_a left +24.0 %' in hot.message, hot.message
    for seed in range(5):
        nominal = check_rows(synthetic(R_OHM, EMF, 0.05, 10 + seed), MODEL)
        assert not nominal.flagged and all(abs(p.z) < Z_FLAG for p in nominal.parameters), nominal.as_dict()


@pytest.mark.timeout(30)
def test_a_small_real_error_below_the_tolerance_is_not_flagged() -> None:
    """R_a +3 % without noise: many std off, but under REL_TOL, so not flagged; the K_b of one wheel 8 %
    off is."""
    small = check_rows(synthetic(1.03 * R_OHM, EMF, 0.0, 2), MODEL)
    assert REL_TOL > 0.03 and not small.flagged, small.message
    assert all(abs(p.z) > Z_FLAG for p in small.parameters if p.parameter == 'R_a'), small.as_dict()
    kb = check_rows(synthetic(R_OHM, 0.92 * EMF, 0.01, 3), MODEL)
    assert kb.flagged and 'K_b left -8.0 %' in kb.message, kb.message


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'evarobot_lowlevel', *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.timeout(120)
def test_sim_summary_flags_a_hot_motor_with_effort_and_not_the_nominal_one() -> None:
    """`evarobot sim --json -`, 12 s: R_a +25 % flagged (both wheels, about +25 %) and its payload std widened
    by the margin; the nominal plant not flagged and not widened."""
    hot = json.loads(_cli('sim', '--set', 'sim.duration_s=12', '--set', 'plant.motor.resistance_ohm=0.776915',
                          '--json', '-').stdout)
    assert hot['model_mismatch_flagged'] is True, hot['model_mismatch']
    rel = [p['relative'] for p in hot['model_mismatch']['parameters'] if p['parameter'] == 'R_a']
    assert len(rel) == 2 and all(abs(r - 0.25) < 0.01 for r in rel), rel
    # R_a does not enter the torque from effort: widened by the margin alone
    assert FLAGGED_STD_MARGIN > 1.0
    assert hot['payload_std_kg'] == pytest.approx(FLAGGED_STD_MARGIN * hot['payload_std_noise_only_kg'], rel=1e-9)
    nominal = json.loads(_cli('sim', '--set', 'sim.duration_s=12', '--json', '-').stdout)
    assert nominal['model_mismatch_flagged'] is False, nominal['model_mismatch']
    assert 'payload_std_noise_only_kg' not in nominal  # an unflagged run's std is never changed
    assert 'fits the model' in nominal['model_mismatch']['message']


@pytest.mark.timeout(120)
def test_one_motor_constant_low_widens_the_payload_interval(tmp_path) -> None:
    """K_t and K_b -10 % (one motor constant), effort as the model's K_t x current: the K_b misfit is
    flagged and the payload std widened by about 10 % of the total mass."""
    res = _cli('sim', '--set', 'sim.duration_s=12', '--set', 'plant.motor.torque_constant_nm_per_a=0.0165141',
               '--set', 'plant.motor.back_emf_constant_v_s_per_rad=0.0165096', '--json', '-')
    s = json.loads(res.stdout)
    assert s['model_mismatch_flagged'] is True and 'K_b left -10.0 %' in s['model_mismatch']['message'], s
    assert s['payload_std_kg'] > s['payload_std_noise_only_kg'] + 1.0, s


@pytest.mark.timeout(180)
def test_estimate_of_a_bag_prints_the_flag_line(tmp_path) -> None:
    """`evarobot estimate` of a 6 s sim bag of a hot motor prints model_mismatch_flagged: true with the
    equation and size; of the nominal robot, false."""
    for resistance, flagged in ((0.776915, 'true'), (-1.0, 'false')):
        bag = tmp_path / f'bag{flagged}'
        sim = _cli('sim', '--set', 'sim.duration_s=6', '--set', f'plant.motor.resistance_ohm={resistance}',
                   '--bag', str(bag))
        assert sim.returncode == 0, sim.stderr
        res = _cli('estimate', str(bag), '--csv', str(tmp_path / f'{flagged}.csv'), '--no-progress')
        assert res.returncode == 0, res.stderr
        line = [ln for ln in res.stdout.splitlines() if 'model_mismatch_flagged' in ln]
        assert len(line) == 1 and line[0].strip().startswith(f'model_mismatch_flagged: {flagged}'), res.stdout
        if flagged == 'true':
            assert 'armature equation' in line[0] and 'R_a left +25.0 %' in line[0], line


def _samples(resistance_ohm: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per sample: wheel speeds (n, 2), currents (n, 2), the voltage applied over [t_j-1, t_j) (n, 2)."""
    rng = np.random.default_rng(seed)
    a = math.exp(-resistance_ohm * H_S / L_H)
    beta = (1.0 - a) / resistance_ohm
    vel = 20.0 * np.sin(np.linspace(0.0, 8.0, n))[:, None] + rng.normal(0.0, 0.5, (n, 2))
    volt = rng.uniform(-6.0, 6.0, (n, 2))
    cur = np.zeros((n, 2))
    for j in range(1, n):
        cur[j] = a * cur[j - 1] + beta * (volt[j] - EMF * 0.5 * (vel[j] + vel[j - 1]))
    return vel, cur, volt


@pytest.mark.timeout(30)
def test_the_live_check_finds_the_error_with_voltages_on_time_or_one_sample_late() -> None:
    """LiveCheck fed per sample (as the estimator node feeds it): R_a +25 % flagged at its size whether each
    sample's voltage comes with it or with the next sample; the nominal motor is not flagged."""
    from evarobot_lowlevel.model_check.live import LiveCheck

    per_a = 14 * 0.018349
    for resistance, flagged in ((1.25 * R_OHM, True), (R_OHM, False)):
        vel, cur, volt = _samples(resistance, 3000, 4)
        for late in (0, 1):
            live = LiveCheck(MODEL, per_a)
            for j in range(len(vel)):
                e = volt[j - late] if j >= late else (math.nan, math.nan)
                live.add(vel[j, 0], vel[j, 1], per_a * cur[j, 0], per_a * cur[j, 1], (e[0], e[1], 1))
            chk = live.check()
            assert chk.flagged is flagged, (late, chk.message)
            _, values = live.diagnostic_values(20.0, 0.2, 0.3, 0.01)  # R_a: widened by the margin alone
            assert float(values.get('mass_std_kg', 0.2)) == pytest.approx(0.2 * (FLAGGED_STD_MARGIN if flagged else 1))
            assert ('inertia_std_kg_m2' in values) is flagged
            for p in chk.parameters:
                want = resistance / R_OHM - 1.0 if p.parameter == 'R_a' else 0.0
                assert abs(p.relative - want) < 1e-6, (late, p)


@pytest.mark.timeout(180)
def test_estimate_widens_the_stds_from_when_the_check_flags_by_the_margin_and_the_misfit(tmp_path) -> None:
    """The re-estimate of a bag of a robot whose motor constant is 10 % low (K_t and K_b, effort recorded):
    each estimate's payload and J_t std is the estimator's own until the running check flags, then
    hypot(FLAGGED_STD_MARGIN x own, |rho| x estimate) with that moment's check (rho: the K_b misfit, the
    torque scale error); the last one with the bag's whole check."""
    from evarobot_lowlevel.many_bags.estimate import EstimateOptions, reestimate
    from evarobot_lowlevel.model_check.report import bag_check, model_armature
    from evarobot_lowlevel.model_check.signals import checks_over_time
    from evarobot_lowlevel.replay.checks import check_bag, estimate_segments
    from evarobot_lowlevel.replay.estimate import run_estimator
    from evarobot_lowlevel.replay.inputs import estimator_inputs

    bag = tmp_path / 'weak'
    sim = _cli('sim', '--set', 'sim.duration_s=6', '--set', 'plant.motor.torque_constant_nm_per_a=0.0165141',
               '--set', 'plant.motor.back_emf_constant_v_s_per_rad=0.0165096', '--bag', str(bag))
    assert sim.returncode == 0, sim.stderr
    done = reestimate(bag, EstimateOptions(), copy=False)
    own = estimate_segments(done.bag, done.scenario, check_bag(done.bag, require_wheels=True), run_estimator).estimates
    assert done.check.flagged and len(own) == len(done.result.estimates) > 100
    inp = estimator_inputs(done.bag)
    _, rows = bag_check(inp, done.scenario)
    t_s = (np.asarray(done.result.t_ns, np.int64) - int(inp['stamp_ns'][0])) / 1e9
    checks = checks_over_time(rows, model_armature(done.scenario), t_s)
    flagged = [chk.flagged for chk in checks]
    assert not flagged[0] and flagged[-1] and 0 < flagged.index(True) < len(flagged) - 10, flagged.index(True)
    for est, raw, chk in zip(done.result.estimates, own, checks):
        rho = abs(chk.torque_scale_error('effort'))
        if not chk.flagged:
            assert (est.mass_std_kg, est.inertia_std_kg_m2) == (raw.mass_std_kg, raw.inertia_std_kg_m2)
            continue
        assert 0.07 < rho < 0.13, rho  # about the 10 % the motor constant is off
        assert est.mass_std_kg == pytest.approx(math.hypot(FLAGGED_STD_MARGIN * raw.mass_std_kg, rho * raw.mass_kg),
                                                rel=1e-12)
        assert est.inertia_std_kg_m2 == pytest.approx(
            math.hypot(FLAGGED_STD_MARGIN * raw.inertia_std_kg_m2, rho * raw.inertia_kg_m2), rel=1e-12)
    last = done.result.estimates[-1]
    whole = abs(done.check.torque_scale_error('effort'))
    assert last.mass_std_kg == pytest.approx(math.hypot(FLAGGED_STD_MARGIN * own[-1].mass_std_kg,
                                                        whole * own[-1].mass_kg), rel=1e-6)
