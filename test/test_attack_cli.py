"""Attacks on the CLI's paths and numbers (issue 31): every case ends in a one-line error with exit 2, or a
bounded run that says what it did; never a traceback, a hang, or an input that changed.

Output paths that are, hold, or lie inside an input (bags, their own files, parameter files), --overwrite
on what evarobot did not make, read-only folders (refused before any work), bounded parameter files,
range-checked numbers, and --overwrite that keeps the earlier output until the new one is complete.
All cases run in one interpreter (attack_bags.run_cases); each is then checked as its own test.
"""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest

from attack_bags import digest, one_line_error, run_cases, sim_bag
from conftest import ROOT, ros_env
from dds_domains import free_domain

PARAMS = '/**:\n  ros__parameters:\n    sim:\n      duration_s: 0.5\n'
R = '{R}'  # replaced by the module's folder

# name → (argv with {R}, expected): ('error', text in the one stderr line) or ('ok', text in stdout)
CASES: dict[str, tuple[list[str], tuple[str, str]]] = {}


def case(name: str, argv: str | list[str], expect: tuple[str, str]) -> None:
    """Add one case (argv as a string is split on blanks)."""
    assert name not in CASES, name
    CASES[name] = (argv.split() if isinstance(argv, str) else argv, expect)


# ---- outputs around inputs ---------------------------------------------------------------------------
for ow in ('', ' --overwrite'):
    tag = 'overwrite' if ow else 'plain'
    for target, needle in (('.', 'contains the input'), ('..', 'contains the input'), ('{R}', 'contains the input'),
                           ('{R}/bag', 'is the input'), ('{R}/bag/inner', 'inside'), ('{R}/bag/bag_0.mcap', 'inside'),
                           ('{R}/bag/metadata.yaml', 'inside'), ('{R}/p.yaml', 'the input')):
        case(f'estimate --out {target} {tag}', f'estimate {R}/bag --out {target} --params {R}/p.yaml{ow}',
             ('error', needle))
    for target, needle in (('{R}/bag/bag_0.mcap', 'inside'), ('{R}/bag/metadata.yaml', 'inside'),
                           ('{R}/bag/new.csv', 'inside'), ('{R}/bag', 'is the input'), ('{R}/p.yaml', 'is the input'),
                           ('{R}', 'contains the input')):
        case(f'estimate --csv {target} {tag}', f'estimate {R}/bag --csv {target} --params {R}/p.yaml{ow}',
             ('error', needle))
    for target, needle in (('{R}/D', 'contains the input'), ('{R}/D/in', 'is the input'), ('{R}/D/in/x', 'inside'),
                           ('{R}/bag/metadata.yaml', 'inside'), ('{R}', 'contains the input')):
        case(f'analyze --out {target} {tag}', f'analyze {R}/D/in {R}/bag --out {target} --no-progress{ow}',
             ('error', needle))
    case(f'estimate mcap file input, --out beside it {tag}', f'estimate {R}/bag/bag_0.mcap --out {R}/bag/x{ow}',
         ('error', 'inside'))
    case(f'sim --bag inside a bag {tag}', f'sim --duration 0.5 --bag {R}/bag/inner{ow}', ('error', 'inside the bag'))
    case(f'sim --json inside a bag {tag}', f'sim --duration 0.5 --json {R}/bag/s.json{ow}', ('error', 'inside the bag'))
    case(f'sim --json is --params {tag}', f'sim --params {R}/p.yaml --json {R}/p.yaml{ow}', ('error', 'the input'))
    case(f'sim --bag holds --params {tag}', f'sim --params {R}/P/p.yaml --bag {R}/P{ow}', ('error', 'contains the input'))
    case(f'sim --json inside --bag {tag}', f'sim --duration 0.5 --bag {R}/newbag --json {R}/newbag/s.json{ow}',
         ('error', 'output'))
    case(f'run --bag inside a bag {tag}', f'run --duration 1 --bag {R}/bag/inner{ow}', ('error', 'inside the bag'))
    case(f'run --json is --params {tag}', f'run --params {R}/p.yaml --json {R}/p.yaml{ow}', ('error', 'the input'))

# ---- --overwrite replaces only what evarobot made -----------------------------------------------------
case('estimate --out over a foreign folder', f'estimate {R}/bag --out {R}/plain --overwrite', ('error', 'not made by evarobot'))
case('analyze --out over a foreign folder', f'analyze {R}/bag --out {R}/plain --overwrite', ('error', 'not made by evarobot'))
case('sim --bag over a foreign folder', f'sim --duration 0.5 --bag {R}/plain --overwrite', ('error', 'not made by evarobot'))
case('sim --bag over a foreign bag', f'sim --duration 0.5 --bag {R}/D/in --overwrite', ('error', 'not made by evarobot'))
case('estimate --out over a foreign bag', f'estimate {R}/bag --out {R}/D/in --overwrite', ('error', 'not made by evarobot'))
case('estimate --csv over a foreign file', f'estimate {R}/bag --csv {R}/keep.csv --overwrite', ('error', 'not made by evarobot'))
case('sim --json over a foreign file', f'sim --duration 0.5 --json {R}/keep.json --overwrite', ('error', 'not made by evarobot'))
case('estimate --out over a symlink', f'estimate {R}/bag --out {R}/link --overwrite', ('error', 'input'))
case('analyze --out over a symlink to a folder', f'analyze {R}/bag --out {R}/plainlink --overwrite', ('error', 'symbolic link'))
case('estimate --csv over a device', f'estimate {R}/bag --csv /dev/null --overwrite', ('error', 'not a regular file'))
case('estimate --out is a file', f'estimate {R}/bag --out {R}/keep.csv --overwrite', ('error', 'not a folder'))
case('estimate --csv existing, no flag', f'estimate {R}/bag --csv {R}/keep.csv', ('error', '--overwrite'))
case('estimate --csv missing folder', f'estimate {R}/bag --csv {R}/no/x.csv', ('error', 'does not exist'))
case('analyze --out missing parent', f'analyze {R}/bag --out {R}/no/a', ('error', 'does not exist'))
for cmd, argv in (('estimate --csv', f'estimate {R}/bag --csv {R}/ro/x.csv'),
                  ('estimate --out', f'estimate {R}/bag --out {R}/ro/x'),
                  ('analyze --out', f'analyze {R}/bag --out {R}/ro/a --no-progress'),
                  ('sim --json', f'sim --duration 0.5 --json {R}/ro/s.json'),
                  ('sim --bag', f'sim --duration 0.5 --bag {R}/ro/b'),
                  ('run --json', f'run --duration 1 --json {R}/ro/r.json')):
    case(f'{cmd} into a read-only folder', argv, ('error', 'Read-only'))
case('own csv: first', f'estimate {R}/bag --csv {R}/own.csv --no-progress', ('ok', 'wrote'))
case('own csv: again with --overwrite', f'estimate {R}/bag --csv {R}/own.csv --overwrite --no-progress', ('ok', 'wrote'))
case('own analysis: first', f'analyze {R}/bag --out {R}/own_a --no-progress', ('ok', 'metrics.json'))
case('own analysis: again with --overwrite', f'analyze {R}/bag --out {R}/own_a --overwrite --no-progress', ('ok', 'metrics.json'))
case('own analysis: a failing replacement keeps it', f'analyze {R}/garbage --out {R}/own_a --overwrite --no-progress',
     ('error', 'garbage'))
case('own estimate bag: first', f'estimate {R}/bag --out {R}/own_e --estimates-only --no-progress', ('ok', 'wrote'))
case('own estimate bag: again', f'estimate {R}/bag --out {R}/own_e --estimates-only --overwrite --no-progress',
     ('ok', 'wrote'))

# ---- bounded parameter files ---------------------------------------------------------------------------
for name, needle in (('huge.yaml', 'larger than'), ('lines.yaml', 'lines'), ('alias.yaml', 'aliases'),
                     ('folder.yaml', 'cannot read'), ('binary.yaml', 'not a text file'), ('missing.yaml', 'cannot read')):
    case(f'sim --params {name}', f'sim --params {R}/{name}', ('error', needle))
    case(f'estimate --params {name}', f'estimate {R}/bag --params {R}/{name} --csv {R}/x.csv', ('error', needle))
case('sim --params /dev/zero', 'sim --params /dev/zero', ('error', 'larger than'))

# ---- numbers --------------------------------------------------------------------------------------------
for rate in ('1e-300', '0', '-1', 'nan', 'inf', '0.001', '1e308', 'x'):
    case(f'play --rate {rate}', f'play {R}/bag --rate {rate}', ('error', '--rate'))
for off in ('1e308', 'nan', '-1', '1e6'):
    case(f'play --start-offset {off}', f'play {R}/bag --start-offset {off}', ('error', '--start-offset'))
for value in ('1e-6', '0.5', 'nan', '-1', 'inf', 'x'):
    case(f'sim --max-bag-duration {value}', f'sim --duration 1 --max-bag-duration {value} --bag {R}/split_d',
         ('error', '--max-bag-duration'))
for value in ('1', '100', '86015', '-1', '1.5', '1e9'):
    case(f'sim --max-bag-size {value}', f'sim --duration 1 --max-bag-size {value} --bag {R}/split_s',
         ('error', '--max-bag-size'))
for change in ('1e308:5', 'inf:5', 'nan:5', '5:1e308', '-1:5', '100:5', '0.5:nan', '1:51', '1e308'):
    case(f'sim --payload-change {change}', ['sim', '--duration', '1', '--payload-change', change],
         ('error', '--payload-change'))
for change in ('1e308:5', '100:5', 'inf:1'):
    case(f'sim --set payload.changes={change}', ['sim', '--duration', '1', '--set', f'payload.changes={change}'],
         ('error', 'payload.changes'))
for flags, needle in ((['--duration', '1', '--set', 'sim.duration_s=1e9'], 'both given'),
                      (['--duration', '1', '--set', 'sim.duration_s=2'], 'both given'),
                      (['--payload', '5', '--set', 'payload.mass_kg=1'], 'both given'),
                      (['--seed', '1', '--set', 'disturbance.seed=2'], 'both given'),
                      (['--set', 'sim.duration_s=1e9'], 'sim.duration_s'),
                      (['--duration', 'nan'], '--duration'), (['--duration', '1e308'], '--duration'),
                      (['--duration', '-1'], '--duration'), (['--duration', 'inf'], '--duration')):
    case(f'sim {" ".join(flags)}', ['sim', *flags], ('error', needle))
for ns in ('//x', 'x/', '/x//y', 'a b', '/1x', '///'):
    case(f'run --namespace {ns!r}', ['run', '--duration', '1', '--namespace', ns], ('error', '--namespace'))
for cmd in ('info', 'estimate', 'analyze', 'play', 'recover'):
    for target in ('/dev/null', '{R}/fifo', '{R}/junkdir'):
        extra = {'estimate': ['--csv', f'{R}/x.csv'], 'analyze': ['--out', f'{R}/x_a']}.get(cmd, [])
        case(f'{cmd} {target.replace("{R}/", "")}', [cmd, target, *extra], ('error', ''))


@pytest.fixture(scope='module')
def world(tmp_path_factory):
    """The module's folder with its inputs, the cases' results, and the inputs' digests before and after."""
    root = tmp_path_factory.mktemp('attack_cli')
    sim_bag(root / 'bag', duration_s=2.0)
    (root / 'D').mkdir()
    shutil.copytree(root / 'bag', root / 'D' / 'in')
    (root / 'p.yaml').write_text(PARAMS)
    (root / 'P').mkdir()
    (root / 'P' / 'p.yaml').write_text(PARAMS)
    (root / 'plain').mkdir()
    (root / 'plain' / 'keep.txt').write_text('keep me\n')
    (root / 'keep.csv').write_text('keep me\n')
    (root / 'keep.json').write_text('keep me\n')
    (root / 'link').symlink_to(root / 'bag')
    (root / 'plainlink').symlink_to(root / 'plain')
    (root / 'garbage').mkdir()
    (root / 'garbage' / 'metadata.yaml').write_text('rosbag2_bagfile_information: 5\n')
    (root / 'garbage' / 'garbage_0.mcap').write_bytes(os.urandom(3000))
    os.mkfifo(root / 'fifo')
    (root / 'junkdir').mkdir()
    (root / 'junkdir' / 'notes.txt').write_text('not a bag\n')
    section = 'n{0}:\n  ros__parameters:\n    sim:\n      duration_s: 1.0\n'
    (root / 'huge.yaml').write_text(PARAMS + ''.join(section.format(i) for i in range(300_000)))
    (root / 'lines.yaml').write_text(PARAMS + '#\n' * 6000)
    (root / 'alias.yaml').write_text('a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a]\n'
                                     'c: &c [*b, *b, *b, *b, *b, *b, *b, *b]\n' + PARAMS)
    (root / 'folder.yaml').mkdir()
    (root / 'binary.yaml').write_bytes(bytes(range(256)) * 4)
    ro = root / 'ro'
    ro.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'ro,size=1m', 'tmpfs', str(ro)],
                             capture_output=True).returncode == 0
    protected = [root / n for n in ('bag', 'D', 'p.yaml', 'P', 'plain', 'keep.csv', 'keep.json', 'garbage', 'junkdir')]
    before = digest(protected)
    cases = {name: [a.replace(R, str(root)) for a in argv] for name, (argv, _) in CASES.items()
             if mounted or '/ro/' not in ' '.join(argv)}
    try:
        env = ros_env(free_domain(), MPLBACKEND='Agg', PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')]))
        results = run_cases(cases, root, env, limit_s=30.0)  # run in `root`: '.' and '..' hold the inputs
    finally:
        if mounted:
            subprocess.run(['umount', str(ro)], check=False)
    yield {'root': root, 'results': results, 'before': before, 'after': digest(protected), 'mounted': mounted}


@pytest.mark.timeout(600)
@pytest.mark.parametrize('name', list(CASES))
def test_attack(world, name):
    argv, (kind, needle) = CASES[name]
    if '/ro/' in ' '.join(argv) and not world['mounted']:
        pytest.skip('cannot mount a read-only tmpfs here')
    res = world['results'].get(name)
    assert res is not None, f'{name}: no result (the driver died before it)'
    assert res['code'] not in ('hang', 'traceback'), f'{name}: {res["code"]}\n{res["stderr"][-2000:]}'
    assert res['elapsed_s'] < 30.0
    if kind == 'error':
        assert one_line_error(res), f'{name}: exit {res["code"]}\n{res["stderr"][-1500:]}\n{res["stdout"][-500:]}'
        assert needle in res['stderr'], res['stderr']
    else:
        assert res['code'] == 0, f'{name}: exit {res["code"]}\n{res["stderr"][-1500:]}'
        assert needle in res['stdout'], res['stdout']
        assert 'Traceback' not in res['stderr']
    assert world['after'] == world['before'], 'an input changed'


@pytest.mark.timeout(60)
def test_refusals_come_before_any_work(world):
    """A refused output costs no work: every refusal of a path ends within 2 s."""
    slow = {n: round(r['elapsed_s'], 2) for n, r in world['results'].items()
            if r['code'] == 2 and CASES[n][1][0] == 'error' and ('--out' in n or '--csv' in n or 'read-only' in n)
            and r['elapsed_s'] > 2.0}
    assert not slow, slow


@pytest.mark.timeout(60)
def test_overwrite_replaces_only_own_and_keeps_it_on_failure(world):
    root = world['root']
    res = world['results']
    assert (root / 'own_a' / '.evarobot-output').is_file() and (root / 'own_a' / 'metrics.json').is_file()
    assert one_line_error(res['own analysis: a failing replacement keeps it'])
    assert not list(root.glob('.own_a.replaced-*'))  # put back, not left aside
    assert list(root.glob('own_a.incomplete-*')) or not (root / 'own_a.incomplete').exists()
    assert (root / 'own.csv').read_text().startswith('time_s,')
    assert (root / 'own_e' / '.evarobot-output').is_file()
    assert (root / 'keep.csv').read_text() == 'keep me\n' and (root / 'plain' / 'keep.txt').read_text() == 'keep me\n'
    assert len(CASES) >= 100
