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
               'change_carry_cd_std_m': 0.02, 'drift_memory_s': 7.0, 'drift_threshold': 0.6, 'drift_alarm': 12.0,
               'drift_alarm_s': 0.5, 'drift_accept': 12.0, 'drift_accept_s': 1.0, 'drift_commit_s': 1.0,
               'drift_max_std_kg': 0.45,
               'early_prior_blocks': 50.0, 'early_prior_s': 10.0}
    assert {name: getattr(est, name) for name in studied} == studied


@pytest.mark.timeout(30)
def test_a_deprecated_name_is_read_as_its_name_now(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`estimator.change_threshold` (flat, before the groups) is `estimator.robust.change.threshold`, noted once."""
    from evarobot_lowlevel import parameters

    old, new = 'estimator.change_threshold', 'estimator.robust.change.threshold'
    assert Scenario().to_flat()[new] == 10.0 and old not in Scenario().to_flat()
    parameters._NOTED.discard(old)  # noted once per process: start from not noted
    assert Scenario().with_overrides({old: 3.0}) == Scenario().with_overrides({new: 3.0})
    assert Scenario().with_overrides({old: 4.0}).estimator.change_threshold == 4.0
    assert capsys.readouterr().err == f'note: {old} is deprecated, read as {new}\n'
    path = tmp_path / 'old.yaml'
    path.write_text('/**:\n  ros__parameters:\n    estimator:\n      change_threshold: 5.0\n      drift_alarm: 0.0\n')
    assert load_scenario(path) == Scenario().with_overrides({new: 5.0, 'estimator.robust.drift.alarm': 0.0})
    assert capsys.readouterr().err == 'note: estimator.drift_alarm is deprecated, read as estimator.robust.drift.alarm\n'
    path.write_text('/**:\n  ros__parameters:\n    estimator:\n      change_threshold: 5.0\n'
                    '      robust:\n        change:\n          threshold: 6.0\n')
    with pytest.raises(ParameterError, match=f'{old} and {new} are the same parameter'):
        load_scenario(path)
    with pytest.raises(ParameterError, match="unknown parameter 'estimator.change.threshold'"):
        Scenario().with_overrides({'estimator.change.threshold': 1.0})  # a group needs its full name
    renamed = {old: new for cls in (type(c) for c in vars(Scenario()).values()) for old, new in
               cls.deprecated_names().items()}
    assert len(renamed) == 28 and all(n.startswith(('estimator.paper.', 'estimator.robust.')) for n in renamed.values())
    with pytest.raises(ParameterError, match="unknown parameter 'estimator.noise_start_s'"):
        Scenario().with_overrides({'estimator.noise_start_s': 1.0})  # new in its group: no flat name to keep
