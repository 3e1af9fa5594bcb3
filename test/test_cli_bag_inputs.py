"""Bad paths and parameter files for the bag commands: one line and exit 2; outputs never silently replaced."""

from __future__ import annotations

import os

from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.sim.output.write import write_sim_bag

from conftest import ROOT  # noqa: E402
from attack_bags import run_cases  # noqa: E402

YAML_CASES = {
    'duplicate key': ('/**:\n  ros__parameters:\n    sim:\n      duration_s: 5.0\n      duration_s: 6.0\n',
                      "duplicate key 'duration_s'"),
    'quoted number': ("/**:\n  ros__parameters:\n    sim:\n      duration_s: '5'\n", "quoted number '5'"),
    'binary': (None, 'not a text file'),
}


def _run_all(runs: list[list[str]]) -> list[dict]:
    found = run_cases({str(i): argv for i, argv in enumerate(runs)}, ROOT, dict(os.environ), limit_s=120.0)
    return [found[str(i)] for i in range(len(runs))]


def test_bad_paths_and_parameter_files(tmp_path):
    bag = tmp_path / 'bag'
    write_sim_bag(bag, synthetic_log(1.0))
    existing = tmp_path / 'exists.csv'
    existing.write_text('keep me\n')
    (tmp_path / 'outdir').mkdir()
    (tmp_path / 'outdir' / 'keep').write_text('keep me\n')
    yamls = {}
    for name, (text, _) in YAML_CASES.items():
        path = tmp_path / f'{name.replace(" ", "_")}.yaml'
        if text is None:
            path.write_bytes(bytes(range(256)) * 3)
        else:
            path.write_text(text)
        yamls[name] = path
    cases = {  # name → (argv, text the one error line contains)
        'sim --bag empty': (['sim', '--bag', ''], 'empty path'),
        'info empty': (['info', ''], 'empty path'),
        'analyze --out empty': (['analyze', str(bag), '--out', ''], 'empty path'),
        'analyze --out existing': (['analyze', str(bag), '--out', str(tmp_path / 'outdir')], '--overwrite'),
        'analyze --out is the bag': (['analyze', str(bag), '--out', str(bag), '--overwrite'], 'input'),
        'estimate --csv existing': (['estimate', str(bag), '--csv', str(existing)], '--overwrite'),
        'estimate --out existing': (['estimate', str(bag), '--out', str(tmp_path / 'outdir')], '--overwrite'),
        'estimate --out empty': (['estimate', str(bag), '--out', ''], 'empty path'),
        'recover empty': (['recover', '   '], 'empty path'),
        'play --start-offset huge': (['play', str(bag), '--start-offset', '1e308'], 'finite number'),
        'play --clock huge': (['play', str(bag), '--clock', '1e308'], 'finite number'),
        'play --rate nan': (['play', str(bag), '--rate', 'nan'], 'finite number'),
        'demo --out empty': (['demo', '--out', ''], 'empty path'),
    }
    for name, path in yamls.items():
        cases[f'sim --params {name}'] = (['sim', '--duration', '0.1', '--params', str(path)], YAML_CASES[name][1])
        cases[f'estimate --params {name}'] = (['estimate', str(bag), '--csv', str(tmp_path / 'x.csv'), '--params',
                                              str(path)], YAML_CASES[name][1])
    results = _run_all([argv for argv, _ in cases.values()])
    for (name, (_, text)), res in zip(cases.items(), results):
        lines = res['stderr'].strip().splitlines()
        assert res['code'] == 2 and len(lines) == 1, (name, res)
        assert text in lines[0], (name, lines[0])
    assert existing.read_text() == 'keep me\n' and (tmp_path / 'outdir' / 'keep').exists()
    # --overwrite never replaces what evarobot did not write; it replaces evarobot's own outputs.
    own_csv, own_dir = tmp_path / 'own.csv', tmp_path / 'own'
    results = _run_all([['estimate', str(bag), '--csv', str(existing), '--overwrite', '--no-progress'],
                        ['analyze', str(bag), '--out', str(tmp_path / 'outdir'), '--overwrite', '--no-progress'],
                        ['estimate', str(bag), '--csv', str(own_csv), '--no-progress'],
                        ['analyze', str(bag), '--out', str(own_dir), '--no-progress'],
                        ['estimate', str(bag), '--csv', str(own_csv), '--overwrite', '--no-progress'],
                        ['analyze', str(bag), '--out', str(own_dir), '--overwrite', '--no-progress']])
    assert [r['code'] for r in results] == [2, 2, 0, 0, 0, 0], results
    assert all('not made by evarobot' in r['stderr'] for r in results[:2])
    assert existing.read_text() == 'keep me\n' and (tmp_path / 'outdir' / 'keep').exists()
    assert own_csv.read_text().startswith('time_s,')
    assert (own_dir / 'metrics.json').exists() and (own_dir / '.evarobot-output').exists()
    assert not list(tmp_path.glob('.own*.replaced-*'))
