"""Fuzz: damaged bags through info, analyze, estimate and recover give a one-line error (exit 2) or output
that states its losses; never a traceback, a hang, or a loss nobody mentions."""

from __future__ import annotations

import os
import random
import shutil
from pathlib import Path


from evarobot_lowlevel.bag.mcap_read import scan
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.sim.output.write import write_sim_bag

from attack_bags import run_cases  # noqa: E402
from conftest import ROOT  # noqa: E402

def _variants(good: Path, root: Path) -> dict[str, tuple[Path, bool]]:
    """name → (bag path, whether messages are lost)."""
    rng = random.Random(11)
    mcap = next(good.glob('*.mcap'))
    data = mcap.read_bytes()
    size = len(data)
    out: dict[str, tuple[Path, bool]] = {}

    def make(name: str, content: bytes | None, meta: str | None = None, lossy: bool = True) -> None:
        bag = root / name
        shutil.copytree(good, bag)
        if content is not None:
            (bag / mcap.name).write_bytes(content)
        if meta == 'delete':
            (bag / 'metadata.yaml').unlink()
        elif meta is not None:
            (bag / 'metadata.yaml').write_text(meta)
        out[name] = (bag, lossy)

    for k, frac in enumerate((0.0, 0.001, 0.1, 0.3, 0.5, 0.77, 0.9, 0.99, 0.9999)):
        make(f'trunc{k}', data[:int(size * frac)])
    for k in range(20):
        buf = bytearray(data)
        for _ in range((1, 10, 100, 1000)[k % 4]):
            pos = rng.randrange(size)
            buf[pos] ^= 1 << rng.randrange(8)
        make(f'flip{k}', bytes(buf))
    for k, (start, length) in enumerate([(0, 64), (8, 200), (size // 3, 65536), (size // 2, 4096),
                                         (size - 2000, 2000), (size - 40, 40), (rng.randrange(size), 1 << 20),
                                         (rng.randrange(size), 17)]):
        buf = bytearray(data)
        buf[start:start + length] = bytes(len(buf[start:start + length]))
        make(f'zero{k}', bytes(buf))
    for k in range(6):  # random bytes over a region, or the whole file
        buf = bytearray(data)
        start = rng.randrange(size)
        length = rng.choice((16, 300, 5000, size))
        buf[start:start + length] = rng.randbytes(len(buf[start:start + length]))
        make(f'random{k}', bytes(buf))
    make('empty', b'')
    make('garbage', rng.randbytes(5000))
    make('magic_only', data[:8])
    make('dup_tail', data + data[8:size // 4], lossy=False)
    meta = (good / 'metadata.yaml').read_text()
    make('nometa', None, 'delete', lossy=False)
    make('meta_count_string', None, meta.replace('message_count:', 'message_count: "many" #', 1), lossy=False)
    make('meta_huge_count', None, meta.replace('message_count:', 'message_count: 999999999999 #', 1), lossy=False)
    make('meta_garbage', None, '\x00\xff{[', lossy=False)
    make('meta_empty', None, '', lossy=False)
    make('meta_binary', None, rng.randbytes(300).decode('latin-1'), lossy=False)
    make('meta_wrong_file', None, meta.replace(mcap.name, 'other.mcap'), lossy=False)
    make('meta_list', None, '- 1\n- 2\n', lossy=False)
    make('meta_no_files', None, meta.replace('relative_file_paths:', 'relative_file_paths: 5\nx:'), lossy=False)
    for k in range(6):
        buf = bytearray(data)
        for _ in range(3):
            pos = rng.randrange(size)
            buf[pos:pos + 8] = rng.choice((b'\xff' * 8, b'\x00' * 8, b'\x7f\xff\xff\xff\xff\xff\xff\xff'))
        make(f'lengths{k}', bytes(buf))
    return out


def _is_one_line_error(res: dict) -> bool:
    lines = res['stderr'].strip().splitlines()
    return res['code'] == 2 and len(lines) == 1 and 'Traceback' not in res['stderr']


def test_fuzz_corrupted_bags(tmp_path):
    good = tmp_path / 'good'
    write_sim_bag(good, synthetic_log(3.0))
    variants = _variants(good, tmp_path / 'v')
    assert len(variants) >= 60
    runs = []
    for name, (bag, _) in variants.items():
        runs.append(['info', str(bag)])
        runs.append(['analyze', str(bag), '--out', str(tmp_path / 'a' / name), '--no-progress'])
        runs.append(['estimate', str(bag), '--csv', str(tmp_path / f'{name}.csv'), '--no-progress'])
    recovered = {}
    for name, (bag, _) in variants.items():  # recover a copy, so the other commands see the damage
        copy = tmp_path / 'r' / name
        shutil.copytree(bag, copy)
        recovered[name] = copy
        runs.append(['recover', str(copy)])
    (tmp_path / 'a').mkdir()
    env = dict(os.environ, MPLBACKEND='Agg')
    found = run_cases({str(i): argv for i, argv in enumerate(runs)}, ROOT, env, limit_s=120.0)
    results = [found[str(i)] for i in range(len(runs))]  # one interpreter runs them all (attack_bags.DRIVER)
    problems = []
    for res in results:
        command, bag = res['argv'][0], Path(res['argv'][1])
        name = bag.name
        lossy = variants[name][1]
        text = res['stdout'] + res['stderr']
        if res['code'] == 'traceback' or 'Traceback' in text:
            problems.append(f'{command} {name}: traceback\n{res["stderr"][-1500:]}')
        elif res['code'] == 0:
            if lossy and command != 'estimate' and not any(w in text for w in ('lost', 'arning')):
                # a lossy variant read without a word about it: allowed only if the damage hit nothing read
                if command == 'recover' or _silent_loss(variants[name][0]):
                    problems.append(f'{command} {name}: exit 0 without stating losses:\n{text[-800:]}')
        elif not _is_one_line_error(res):
            problems.append(f'{command} {name}: exit {res["code"]}, not one line:\n{res["stderr"][-800:]}')
    heads = [p.splitlines()[0] + ' | ' + p.strip().splitlines()[-1][:200] for p in problems]
    assert not problems, '\n'.join(heads) + '\n\n' + '\n\n'.join(problems[:3])
    codes = [r['code'] for r in results]
    stated = sum(1 for r in results if r['code'] == 0 and ('lost' in r['stdout'] or 'arning' in r['stdout']))
    print(f'fuzz: {len(variants)} variants, {len(results)} runs: {codes.count(2)} one-line errors, '
          f'{codes.count(0)} outputs ({stated} stating losses or warnings), 0 tracebacks')
    assert codes.count(0) > 20 and codes.count(2) > 20  # both kinds of outcome are exercised


def _silent_loss(bag: Path) -> bool:
    """Whether the damaged file reads fewer messages than the good one without listing a loss."""
    files = list(bag.glob('*.mcap'))
    if not files:
        return False
    try:
        found = scan(files[0])
    except ValueError:
        return False
    good = scan(bag.parent.parent / 'good' / files[0].name)
    return not found.losses and len(found.messages) < len(good.messages)
