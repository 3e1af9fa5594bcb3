"""The shipped YAML holds every parameter with its default; loading and validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from evarobot_lowlevel.errors import ParameterError
from evarobot_lowlevel.parameters import read_yaml
from evarobot_lowlevel.sim.params import Scenario, default_params_file, load_scenario

from conftest import ROOT


def test_shipped_yaml_is_complete_and_equals_the_defaults() -> None:
    path = ROOT / 'config' / 'evarobot.yaml'
    assert default_params_file().resolve() == path.resolve()
    flat = read_yaml(path)
    assert set(flat) == set(Scenario().to_flat())
    assert load_scenario(path) == Scenario()


def test_node_entry_overrides_the_wildcard(tmp_path: Path) -> None:
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    payload:\n      mass_kg: 3.0\n'
                    'plant_node:\n  ros__parameters:\n    payload:\n      mass_kg: 4.0\n')
    assert read_yaml(path)['payload.mass_kg'] == 3.0
    assert read_yaml(path, 'plant_node')['payload.mass_kg'] == 4.0


def test_types_are_checked() -> None:
    with pytest.raises(ParameterError, match=r'encoder.counts_per_rev = 2.5 is invalid: must be an integer'):
        Scenario().with_overrides({'encoder.counts_per_rev': 2.5})
    with pytest.raises(ParameterError, match='limits.linear_has_velocity_limits'):
        Scenario().with_overrides({'limits.linear_has_velocity_limits': 3})
    with pytest.raises(ParameterError, match='package.xml: (not valid YAML|expected a mapping of node names)'):
        read_yaml(ROOT / 'package.xml')


def test_robust_defaults_are_the_ones_the_study_measured() -> None:
    # docs/studies/robust.md's issue-8 tables were measured with exactly these; changing one needs the study rerun.
    est = Scenario().estimator
    studied = {'memory_s': 120.0, 'change_threshold': 10.0, 'change_window_s': 3.0, 'change_accept': 13.0,
               'change_accept_s': 0.2, 'change_commit': 60.0, 'change_commit_s': 1.0, 'change_seed_s': 1.0,
               'change_relocate_s': 6.0, 'change_seed_fade_s': 2.0, 'change_candidate_s': 15.0, 'change_carry': True,
               'change_carry_cd_std_m': 0.02, 'drift_memory_s': 7.0, 'drift_threshold': 1.2, 'drift_alarm': 12.0,
               'drift_alarm_s': 0.5, 'drift_accept': 12.0, 'drift_accept_s': 1.0, 'drift_commit_s': 1.0,
               'drift_max_std_kg': 0.45,
               'early_prior_blocks': 50.0, 'early_prior_s': 10.0}
    assert {name: getattr(est, name) for name in studied} == studied
