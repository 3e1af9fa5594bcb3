"""A payload estimate below 0 is reported as 0, and the mass beside it as the robot's own: estimator/inertia's
m is robot mass + payload_mass on every row, in `evarobot sim`'s bags and in `evarobot estimate`'s."""

from __future__ import annotations

from dds_domains import free_domain

from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.bag.reader import read_bag
from evarobot_lowlevel.estimation.extract import Physical, sanitise
from evarobot_lowlevel.estimation.model import EstimatorModel
from evarobot_lowlevel.sim.params import Scenario

from conftest import evarobot

ROBOT_MASS_KG = Scenario().robot.mass_kg
TOPICS = ('/estimator/inertia', '/estimator/payload_mass', '/diagnostics')
# 0 kg at the default disturbance, seed 2: the robust estimate's mass is below the robot's in most of the
# first 6 s (raw payload down to -1.4 kg)
RUN = ('--payload', 0, '--seed', 2, '--duration', 6, '--estimator', 'robust')


def assert_consistent(bag: Path, rows: int = 301) -> None:
    """m == robot mass + payload_mass on every row, the clamp exercised, and the diagnostics alike."""
    topics = read_bag(bag, TOPICS).topics
    inertia, payload, diag = topics['/estimator/inertia'], topics['/estimator/payload_mass'], topics['/diagnostics']
    np.testing.assert_array_equal(inertia.t_ns, payload.t_ns)
    m, p = inertia.cols['m'], payload.cols['data']
    assert len(m) >= rows and np.all(p >= 0.0), len(m)
    np.testing.assert_allclose(m, ROBOT_MASS_KG + p, rtol=0.0, atol=1e-9)
    assert np.sum(p == 0.0) > 100, np.sum(p == 0.0)  # the raw estimate was below the robot's mass there
    np.testing.assert_allclose(diag.cols['robot_mass_kg'], ROBOT_MASS_KG, rtol=0.0, atol=1e-8)


@pytest.mark.timeout(300)
def test_sim_bag_and_its_estimate_agree_with_the_clamp(tmp_path: Path) -> None:
    sim, again = tmp_path / 'sim', tmp_path / 'again'
    res = evarobot('sim', *RUN, '--bag', sim, domain=free_domain(), timeout=240)
    assert res.returncode == 0, res.stderr
    assert_consistent(sim)
    res = evarobot('estimate', sim, '--out', again, domain=free_domain(), timeout=240)
    assert res.returncode == 0, res.stderr
    assert_consistent(again)


@pytest.mark.timeout(30)
def test_sanitise_clamps_mass_with_payload_and_keeps_the_std() -> None:
    sc = Scenario()
    model = EstimatorModel.build(sc.motor, sc.robot, sc.sim.control_period_s)
    raw = Physical(*(np.array(v, dtype=float) for v in (
        [ROBOT_MASS_KG - 0.5, ROBOT_MASS_KG + 2.0],  # mass
        [-0.5, 2.0],  # payload
        [0.01, 0.02], [0.3, 0.4], [0.35, 0.45],  # d, J_t, J_t with d
        [0.4, 0.2], [0.01, 0.01], [0.05, 0.04])))  # stds
    clean, replaced = sanitise(raw, None, model)
    assert not replaced
    np.testing.assert_array_equal(clean.payload_kg, [0.0, 2.0])
    np.testing.assert_array_equal(clean.mass_kg, [ROBOT_MASS_KG, ROBOT_MASS_KG + 2.0])
    np.testing.assert_array_equal(clean.mass_std_kg, raw.mass_std_kg)  # the unclamped estimate's spread
    np.testing.assert_array_equal(clean.inertia_kg_m2, raw.inertia_kg_m2)
