"""config/evarobot.yaml and docs/parameters.md are the generator's output, and say what the declarations say."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import ROOT
from evarobot_lowlevel import parameters_doc
from evarobot_lowlevel.parameters import read_yaml
from evarobot_lowlevel.sim.params import COMPONENTS, Scenario, load_scenario

TABLE = parameters_doc.NODES


@pytest.mark.timeout(60)
def test_committed_files_are_the_generated_ones() -> None:
    for rel, text in parameters_doc.outputs().items():
        assert (ROOT / rel).read_text(encoding='utf-8') == text, \
            f'{rel} is not current: run python -m evarobot_lowlevel.parameters_doc --write'
    assert parameters_doc.stale(ROOT) == []


@pytest.mark.timeout(60)
def test_check_names_a_stale_file_and_write_makes_it_current(tmp_path: Path) -> None:
    parameters_doc.write(tmp_path)
    assert parameters_doc.stale(tmp_path) == []
    doc = tmp_path / parameters_doc.DOC_PATH
    doc.write_text(doc.read_text(encoding='utf-8').replace('`0.25`', '`0.5`', 1))  # recorder.chunk_s
    assert parameters_doc.stale(tmp_path) == [str(parameters_doc.DOC_PATH)]
    (tmp_path / parameters_doc.YAML_PATH).unlink()
    assert parameters_doc.stale(tmp_path) == [str(parameters_doc.YAML_PATH), str(parameters_doc.DOC_PATH)]


@pytest.mark.timeout(60)
def test_cli_check_passes_and_bad_arguments_are_one_line_exit_2() -> None:
    ok = subprocess.run([sys.executable, '-m', 'evarobot_lowlevel.parameters_doc', '--check'], cwd=ROOT,
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([sys.executable, '-m', 'evarobot_lowlevel.parameters_doc', '--frobnicate'], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr


@pytest.mark.timeout(60)
def test_shipped_yaml_holds_every_default_with_its_type() -> None:
    path = ROOT / parameters_doc.YAML_PATH
    core = read_yaml(path)
    defaults = Scenario().to_flat()
    assert [(k, v, type(v)) for k, v in core.items()] == [(k, v, type(v)) for k, v in defaults.items()]
    assert load_scenario(path) == Scenario()
    assert list(yaml.safe_load(path.read_text(encoding='utf-8'))) == ['/**']  # node entries are comments


@pytest.mark.timeout(60)
def test_each_node_entry_uncommented_holds_its_defaults(tmp_path: Path) -> None:
    text = (ROOT / parameters_doc.YAML_PATH).read_text(encoding='utf-8')
    for node, table in TABLE.items():
        start = text.index(f'# /**/{node}:\n')
        end = text.find('\n\n', start)
        block = text[start:end if end >= 0 else None].splitlines()
        assert all(line.startswith('# ') for line in block), node
        entry = tmp_path / f'{node}.yaml'
        entry.write_text('\n'.join(line[2:] for line in block) + '\n', encoding='utf-8')
        own = read_yaml(entry, node)
        assert [(k, v, type(v)) for k, v in own.items()] == \
            [(s.name, s.default, type(s.default)) for s in table.local], node


@pytest.mark.timeout(60)
def test_every_estimator_parameter_is_in_one_group_in_field_order() -> None:
    cls = COMPONENTS['estimator']
    shown = [e.name for title, entries in parameters_doc.grouped('estimator') for e in entries]
    assert shown == [cls.qualified(f.name) for f in dataclasses.fields(cls)]
    assert all(title and entries for title, entries in parameters_doc.grouped('estimator'))
    text = (ROOT / parameters_doc.DOC_PATH).read_text(encoding='utf-8')
    assert '#### estimator: robust mode: change test and candidates' in text
    assert '| `estimator.robust.change.threshold` | float | `10.0` | [0.0, 1000000.0] |  | estimator |' in text
    deprecated = text.split('## Deprecated names', 1)[1]
    for old, new in cls.deprecated_names().items():
        assert f'| `{old}` | `{new}` |' in deprecated, old
    estimator = read_yaml(ROOT / parameters_doc.YAML_PATH)
    assert estimator['estimator.robust.drift.alarm'] == 12.0 and 'estimator.drift_alarm' not in estimator


@pytest.mark.timeout(60)
def test_units_follow_the_names_and_the_tables_say_read_only_and_live() -> None:
    assert parameters_doc.unit_of('motor.torque_constant_nm_per_a') == 'N m/A'
    assert parameters_doc.unit_of('limits.angular_max_acceleration_radps2') == 'rad/s^2'
    assert parameters_doc.unit_of('motor.gear_ratio') == ''
    for table in TABLE.values():
        for spec in table.local:
            if spec.name.endswith(('_s', '_hz')):  # a node-local unit the name says must be the table's
                assert spec.unit == parameters_doc.unit_of(spec.name), spec.name
    text = (ROOT / parameters_doc.DOC_PATH).read_text(encoding='utf-8')
    assert '| `mode` | str | `lockstep` | one of lockstep\\|realtime\\|async |  | yes |' in text
    assert '| `payload.mass_kg` | float | `0.0` | [0.0, 50.0] | kg | plant |' in text
    assert '| `payload.com_x_m` | float | `-0.05` | [-1.0, 1.0] | m | plant |' in text
    assert '| `motor.gear_ratio` | float | `14.0` | [1.0, 1000.0] |  | - |' in text
