"""Test tiers: every test gets its file's marks from conftest's table or rule, `make test` runs the fast
tier and `make test-all` (CI) everything, with strict marks and a timeout on every test."""

from __future__ import annotations

import configparser
import json
import os
import subprocess
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT, TIERS, needs_kernels, tiers_of

FAST = 'not ros and not slow and not packaging'

# A plugin for a child pytest: the marks and timeout of every collected test, as JSON on stdout.
DUMP = '''
import json

def pytest_collection_finish(session):
    rows = []
    for item in session.items:
        timeout = item.get_closest_marker('timeout')
        rows.append({'file': item.path.name, 'marks': sorted({m.name for m in item.iter_markers()}),
                     'timeout': timeout.args[0] if timeout and timeout.args else None})
    print('TIERS ' + json.dumps(rows))
'''


@pytest.mark.timeout(240)
def test_every_collected_test_has_its_tier_and_a_bounded_time(tmp_path: Path) -> None:
    (tmp_path / 'tierdump.py').write_text(DUMP)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get('PYTHONPATH', '')]))
    done = subprocess.run([PYTHON, '-m', 'pytest', '--collect-only', '-q', '-p', 'tierdump', '-p', 'no:cacheprovider',
                           'test'], cwd=ROOT, env=env, capture_output=True, text=True, timeout=200)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    rows = json.loads(next(line for line in done.stdout.splitlines() if line.startswith('TIERS '))[6:])
    tiers = {'ros', 'slow', 'packaging'}
    fast = [r for r in rows if not tiers & set(r['marks'])]
    assert len(fast) > 100 and len(rows) - len(fast) > 30, (len(fast), len(rows))
    by_file = {r['file']: set(r['marks']) & tiers for r in rows}
    assert by_file['test_nodes_lockstep.py'] == {'ros'} and by_file['test_demo.py'] == {'ros', 'slow'}
    assert by_file['test_packaging.py'] >= {'packaging'} and not by_file['test_first_run.py']
    for row in rows:
        if {'slow', 'packaging'} & set(row['marks']):
            assert row['timeout'] is None or row['timeout'] >= 1800, row


def test_a_new_file_gets_a_tier_from_what_it_imports(tmp_path: Path) -> None:
    starts_nodes = tmp_path / 'test_new_graph.py'
    starts_nodes.write_text('import pytest\nfrom test_nodes_harness import Graph\n')
    imports_rclpy = tmp_path / 'test_new_wire.py'
    imports_rclpy.write_text('import rclpy\n')
    parses = tmp_path / 'test_new_parser.py'
    parses.write_text('from rclpy.serialization import serialize_message\nimport json\n')
    runs = tmp_path / 'test_new_cli.py'
    runs.write_text("import subprocess\nsubprocess.run(['evarobot', 'sim'])\n")
    assert tiers_of(starts_nodes) == ('ros',) and tiers_of(imports_rclpy) == ('ros',)
    assert tiers_of(tmp_path / 'test_nodes_anything.py') == ('ros',)
    assert tiers_of(parses) == () and tiers_of(runs) == ()
    assert needs_kernels(runs) and not needs_kernels(parses)  # a child process must not compile in its timeout
    assert all((ROOT / 'test' / name).exists() for name in TIERS), 'a file of the table is gone'


def test_config_is_strict_and_bounded_and_make_names_both_tiers() -> None:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / 'setup.cfg')
    assert '--strict-markers' in cfg['tool:pytest']['addopts']
    assert int(cfg['tool:pytest']['timeout']) == 600
    assert 'pytest-timeout' in (ROOT / 'requirements-dev.txt').read_text().split()
    makefile = (ROOT / 'Makefile').read_text()
    assert f'FAST := {FAST}' in makefile and '-m "$(FAST)" test' in makefile
    assert ('\ntest-all: install\n\t$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile -m "$(FAST)" test\n'
            '\t$(PY) -m pytest -q -m "not ($(FAST))" test\n') in makefile
    assert (ROOT / '.ci' / 'run').read_text().rstrip().endswith('make test-all')


@pytest.mark.timeout(60)
def test_warm_up_compiles_its_parts_side_by_side_and_says_when_one_fails(tmp_path: Path) -> None:
    from conftest import warm_up

    def part(name: str, code: str = '') -> str:  # a child that notes when it ran
        return (f'import time, pathlib\nt = time.monotonic()\ntime.sleep(1.0)\n{code}\n'
                f'pathlib.Path({str(tmp_path / name)!r}).write_text(f"{{t}} {{time.monotonic()}}")\n')

    said: list[str] = []
    assert warm_up(said.append, {'a': part('a'), 'b': part('b')}, jobs=2)
    (a0, a1), (b0, b1) = (map(float, (tmp_path / n).read_text().split()) for n in 'ab')
    assert a0 < b1 and b0 < a1, 'the two parts did not overlap'
    assert not warm_up(said.append, {'ok': part('c'), 'bad': 'raise SystemExit("no compiler here")'}, jobs=1)
    assert (tmp_path / 'c').exists() and 'bad' in said[-1] and 'no compiler here' in said[-1], said
