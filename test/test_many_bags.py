"""`evarobot analyze --table` and `evarobot estimate BAG BAG...`: one row per bag, in this process or on a real
`dask scheduler` with two `dask worker` processes, the same bits; a damaged bag is its error row; the
output-safety rules of the single-bag commands."""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT, ros_env
from dask_cluster import Cluster
from dds_domains import free_domain

pytest.importorskip('distributed')
pq = pytest.importorskip('pyarrow.parquet')

from evarobot_lowlevel.cli import main  # noqa: E402

PAYLOADS_KG = (0.0, 6.0, 12.0)


def _evarobot(*args: object, env: dict[str, str], timeout: float = 200.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of three 3 s bags (`evarobot sim --bag`), a truncated one and one of garbage."""
    root = tmp_path_factory.mktemp('fleet') / 'fleet'
    root.mkdir()
    env = ros_env(free_domain())
    procs = [subprocess.Popen([PYTHON, '-m', 'evarobot_lowlevel', 'sim', '--duration', '3', '--payload', str(kg),
                               '--seed', str(i), '--bag', str(root / f'b{i}')], cwd=ROOT, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for i, kg in enumerate(PAYLOADS_KG)]
    for proc in procs:
        assert proc.wait(timeout=200) == 0, proc.stderr.read() if proc.stderr else ''
    truncated = root / 'c_truncated'
    truncated.mkdir()
    shutil.copy(root / 'b0' / 'metadata.yaml', truncated)
    (truncated / 'b0_0.mcap').write_bytes((root / 'b0' / 'b0_0.mcap').read_bytes()[:20_000])
    garbage = root / 'd_garbage'
    garbage.mkdir()
    shutil.copy(root / 'b0' / 'metadata.yaml', garbage)
    (garbage / 'b0_0.mcap').write_bytes(bytes(range(256)) * 64)
    (root / 'notes.txt').write_text('not a bag: skipped')
    return root


def _rows(out: Path) -> list[dict[str, object]]:
    return pq.read_table(out / 'bags.parquet').to_pylist()


def _check_rows(rows: list[dict[str, object]], kind: str) -> None:
    """Input order, three good rows with the simulated payloads, two one-line error rows, a missing bag."""
    names = [Path(str(r['bag'])).name for r in rows]
    assert names == ['b0', 'b1', 'b2', 'c_truncated', 'd_garbage', 'missing']
    for row, kg in zip(rows[:3], PAYLOADS_KG):
        assert row['error'] is None, row
        assert isinstance(row['payload_kg'], float) and abs(row['payload_kg'] - kg) < 5.0, row  # 3 s: rough
        assert math.isfinite(row['inertia_kg_m2']) and row['inertia_kg_m2'] > 0  # type: ignore[arg-type]
    for row in rows[3:]:
        assert isinstance(row['error'], str) and '\n' not in row['error'] and row['payload_kg'] is None, row
        assert row['error'].startswith(str(row['bag'])), row  # names the bag as given, not its absolute path
    assert 'no such file or folder' in rows[5]['error']  # type: ignore[operator]
    if kind == 'analyze':
        assert [r['payload_truth_kg'] for r in rows[:3]] == pytest.approx(PAYLOADS_KG, abs=0.25)


@pytest.mark.timeout(400)
def test_in_process_equals_a_real_scheduler_with_two_workers(fleet: Path, tmp_path: Path, capsys) -> None:
    """Both commands over a folder of bags plus a missing one: the same table, bit for bit, in this process, on
    a `dask scheduler` with two `dask worker` processes and (analyze) on the default embedded LocalCluster;
    the progress line on stderr."""
    inputs = [fleet, fleet / 'missing']
    env = ros_env(free_domain())
    local = {}
    for kind in ('analyze', 'estimate'):
        out = tmp_path / f'{kind}_here'
        assert main([kind, *map(str, inputs), '--out', str(out), '--workers', '0', '--no-progress']) == 0
        assert f'{kind}: 6 bags (3 unreadable)' in capsys.readouterr().out
        _check_rows(_rows(out), kind)
        local[kind] = out
    cluster = Cluster(tmp_path, env)
    try:
        address = cluster.start(2)
        for kind in ('analyze', 'estimate'):
            out = tmp_path / f'{kind}_cluster'
            done = _evarobot(kind, *inputs, '--out', out, '--scheduler', address, env=env)
            assert done.returncode == 0, done.stderr
            assert 'on 2 workers' in done.stdout and f'{kind}: [' in done.stderr, done
            assert '6/6 bags (3 unreadable)' in done.stderr
            for name in ('bags.parquet', 'summary.md'):
                assert (out / name).read_bytes() == (local[kind] / name).read_bytes(), (kind, name)
            assert (out / '.evarobot-output').is_file()
    finally:
        cluster.stop()
    embedded = tmp_path / 'analyze_embedded'  # the default for many bags: a LocalCluster sized to the machine
    assert main(['analyze', *map(str, inputs), '--out', str(embedded), '--no-progress']) == 0
    assert ' workers (' in capsys.readouterr().out
    assert (embedded / 'bags.parquet').read_bytes() == (local['analyze'] / 'bags.parquet').read_bytes()
    summary = (local['estimate'] / 'summary.md').read_text()
    assert summary.count('\n| ') == 1 + 6 and 'no such file or folder' in summary


@pytest.mark.timeout(120)
def test_a_row_is_what_the_single_bag_command_prints(fleet: Path, tmp_path: Path, capsys) -> None:
    """`evarobot estimate BAG` (today's output, a bag) and the bag's row of a one-bag table agree."""
    bag = fleet / 'b1'
    assert main(['estimate', str(bag), '--out', str(tmp_path / 'b1_estimate')]) == 0
    printed = capsys.readouterr().out
    assert (tmp_path / 'b1_estimate' / 'metadata.yaml').is_file()  # one bag and no --table: a bag, as before
    assert main(['estimate', str(bag), '--table', '--out', str(tmp_path / 'table'), '--no-progress']) == 0
    assert 'in this process' in capsys.readouterr().out  # one bag: no cluster
    (row,) = _rows(tmp_path / 'table')
    assert f"final: payload {row['payload_kg']:.4f} kg +- {row['payload_half_width_95_kg']:.4f} (95 %)" in printed
    assert row['joint_states'] == 3001 and row['estimator'] == 'robust'


@pytest.mark.timeout(120)
def test_outputs_are_safe_and_errors_one_line(fleet: Path, tmp_path: Path, capsys) -> None:
    """--out inside an input bag or the fleet folder, over a foreign folder, single-bag flags: one line, exit 2,
    nothing written; --overwrite replaces an earlier table and nothing else."""
    bag = fleet / 'b0'
    foreign = tmp_path / 'mine'
    foreign.mkdir()
    (foreign / 'notes.txt').write_text('mine')
    before = sorted(p.name for p in bag.iterdir())
    cases = [
        (['estimate', str(bag), str(fleet / 'b1'), '--out', str(bag / 'table')], 'lies inside the input'),
        (['analyze', str(fleet), '--out', str(fleet / 'table')], 'lies inside the input'),
        (['analyze', str(bag), '--table', '--out', str(foreign), '--overwrite'], 'was not made by evarobot'),
        (['estimate', str(bag), str(fleet / 'b1'), '--csv', str(tmp_path / 'x.csv')], '--csv: not with many bags'),
        (['estimate', str(fleet), '--out', str(tmp_path / 'o'), '--scheduler', 'tcp://127.0.0.1:9', '--workers', '1'],
         '--workers is for the embedded cluster'),
        (['analyze', str(fleet), '--out', str(tmp_path / 'o'), '--scheduler', 'here'], 'expected an address'),
        (['estimate', str(fleet), '--out', str(tmp_path / 'o'), '--forgetting', '7'], '--forgetting: '),
    ]
    for args, message in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and message in err, (args, err)
    assert sorted(p.name for p in bag.iterdir()) == before and not (tmp_path / 'o').exists()
    assert [p.name for p in foreign.iterdir()] == ['notes.txt']
    out = tmp_path / 'table'
    args = ['analyze', str(bag), '--table', '--out', str(out), '--no-progress']
    assert main(args) == 0
    assert main(args) == 2 and 'exists already' in capsys.readouterr().err
    assert main([*args, '--overwrite']) == 0
    assert [r['bag'] for r in _rows(out)] == [str(bag)]
