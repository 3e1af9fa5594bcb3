"""The first run's compile, from an empty numba cache (issue 32, item 3), source trees side by side.

For each source tree (this checkout, and with --base REV that revision unpacked to a temp folder) and each
part, a fresh XDG_CACHE_HOME and child processes with the tree first on PYTHONPATH:
- demo: what `evarobot demo` compiles before its cases (commands/demo.py `_compile_kernels`, live: the
  offline loop and the nodes' kernels), side by side on --jobs processes, as the demo runs them;
- demo-modes: the same with the offline loop once per estimator mode (one kernel serves both: the second
  compiles it again beside the first);
- batch: the first batch-mode call (`simulate_batch` of two short robots), alone;
- warm: after the demo part, in its cache, the offline 60 s paper scenario with the robust estimator,
  CPU seconds, best of --repeat;
- warm-user: the same in the user's cache (compiled there already, or it compiles first), rounds alternated.
Prints the wall seconds per tree and part, the load average, then per kernel (numba dispatcher and
signature) the seconds its compiles took, inclusive and without nested compiles, the heaviest first.

    .venv/bin/python bench/bench_compile.py [--base main] [--tree DIR ...] [--parts demo,batch,warm] [--top 25] [--rounds 1]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from evarobot_lowlevel.first_run import run_side_by_side

ROOT = Path(__file__).resolve().parent.parent

# Each child records the numba:compile events of its dispatchers and writes them as JSON at exit.
_RECORD = '''
import atexit, json, time
import evarobot_lowlevel._jit  # sets NUMBA_CACHE_DIR before numba is imported
from numba.core import event as _event

class _Recorder(_event.Listener):
    """Inclusive and exclusive CPU seconds of each compile (one thread: load on the machine barely counts)."""
    def __init__(self):
        self.stack, self.rows = [], []
    def on_start(self, ev):
        self.stack.append([time.process_time(), 0.0])
    def on_end(self, ev):
        start, nested = self.stack.pop()
        total = time.process_time() - start
        if self.stack:
            self.stack[-1][1] += total
        disp = ev.data['dispatcher']
        func = disp.py_func
        passes = {}
        for cres in disp.overloads.values():  # the compile's passes (nested compiles fall in type inference)
            for stage in (cres.metadata or {}).get('pipeline_times', {}).values():
                for name, t in stage.items():
                    passes[name.split('_', 1)[1]] = passes.get(name.split('_', 1)[1], 0.0) + t.run
        top = sorted(passes.items(), key=lambda kv: -kv[1])[:3]
        self.rows.append([func.__module__ + '.' + func.__qualname__, str(ev.data['args']), total, total - nested,
                          ', '.join(f'{n} {t:.1f}' for n, t in top)])

_recorder = _Recorder()
_event.register('numba:compile', _recorder)
atexit.register(lambda: open(OUT_PATH, 'w').write(json.dumps({'cpu': time.process_time(), 'rows': _recorder.rows})))
'''
_SHORT = ("from evarobot_lowlevel.sim.params import Scenario\n"
          "short = Scenario().with_overrides({'sim.duration_s': 0.05})\n")
_SIM = 'from evarobot_lowlevel.sim.run import simulate\n'
_ROBUST = _SHORT + _SIM + 'simulate(short)\n'
_NODES = _SHORT + 'from evarobot_lowlevel.nodes.warm import warm_kernels\nwarm_kernels(short)\n'
PARTS = {
    'demo': {'offline': _ROBUST, 'nodes': _NODES},
    'demo-modes': {'offline robust': _ROBUST,
                   'offline paper': _SHORT + _SIM + "simulate(short.with_overrides({'estimator.mode': 'paper'}))\n",
                   'nodes': _NODES},
    'batch': {'batch': _SHORT + 'from evarobot_lowlevel.sim.batch import simulate_batch\n'
                                'simulate_batch([short, short])\n'},
}
_WARM = '''
import time
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
scenario = Scenario()
simulate(scenario.with_overrides({{'sim.duration_s': 0.05}}))
best = min(_t for _t in (_cpu(simulate, scenario) for _ in range({repeat})))
print(best)
'''
_CPU = 'import time\ndef _cpu(f, *a):\n    t = time.process_time(); f(*a); return time.process_time() - t\n'


def unpack(rev: str) -> Path:
    """`rev` of this repository as a source tree in a temp folder."""
    folder = Path(tempfile.mkdtemp(prefix='bench_compile_base_'))
    archive = subprocess.run(['git', '-C', str(ROOT), 'archive', rev, 'evarobot_lowlevel'], capture_output=True,
                             check=True).stdout
    subprocess.run(['tar', '-x', '-C', str(folder)], input=archive, check=True)
    return folder


def child_env(tree: Path, cache: str | None) -> dict[str, str]:
    """The environment of a child: `tree` first on PYTHONPATH, the cache folder `cache` (None: the user's),
    numba on, no bytecode written into the tree."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tree), os.environ.get('PYTHONPATH', '')]),
               PYTHONDONTWRITEBYTECODE='1')
    if cache is not None:
        env['XDG_CACHE_HOME'] = cache
    env.pop('NUMBA_CACHE_DIR', None)
    env.pop('EVAROBOT_NO_NUMBA', None)
    return env


def compile_part(tree: Path, part: str, cache: str, jobs: int) -> tuple[float, list[float], list[list]]:
    """Wall seconds of one part's snippets side by side in `cache`, each child's CPU seconds, and every compile
    event of its children."""
    records = Path(tempfile.mkdtemp(prefix='bench_compile_rec_'))
    print(f'{tree} {part}: cache {cache}', flush=True)
    snippets = {name: _RECORD.replace('OUT_PATH', repr(str(records / f'{i}.json'))) + code
                for i, (name, code) in enumerate(PARTS[part].items())}
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(child_env(tree, cache))
    try:
        start = time.monotonic()
        failed = run_side_by_side(snippets, jobs, cwd=tree)
        wall = time.monotonic() - start
    finally:
        os.environ.clear()
        os.environ.update(saved)
    if failed:
        sys.exit(f'{tree} {part}: {failed}')
    rows: list[list] = []
    cpus = []
    for path in sorted(records.glob('*.json')):
        record = json.loads(path.read_text())
        rows.extend(record['rows'])
        cpus.append(record['cpu'])
    shutil.rmtree(records, ignore_errors=True)
    return wall, cpus, rows


def warm_run(tree: Path, cache: str | None, repeat: int) -> float:
    """CPU seconds of the offline 60 s run with a compiled cache, best of `repeat`."""
    done = subprocess.run([sys.executable, '-c', _CPU + _WARM.format(repeat=repeat)], env=child_env(tree, cache),
                          cwd=tree, capture_output=True, text=True, check=True)
    return float(done.stdout.split()[-1])


def main() -> int:
    """Every tree and part, alternated round by round; the table and the heaviest kernels."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--base', metavar='REV', help='also a revision of this repository, e.g. main')
    parser.add_argument('--tree', action='append', default=[], metavar='DIR',
                        help='a source tree to measure (repeatable; default: this checkout)')
    parser.add_argument('--parts', default='demo,batch,warm')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1, help='processes of a part at once')
    parser.add_argument('--rounds', type=int, default=1)
    parser.add_argument('--repeat', type=int, default=3, help='warm runs per tree, best taken')
    parser.add_argument('--top', type=int, default=25, help='kernels listed per tree and part')
    parser.add_argument('--keep', action='store_true', help='keep the caches (their folders are printed)')
    args = parser.parse_args()
    trees = {Path(d).resolve().name: Path(d).resolve() for d in args.tree} or {'this': ROOT}
    if args.base:
        trees[args.base] = unpack(args.base)
    parts = args.parts.split(',')
    results: dict[tuple[str, str], list[str]] = {}
    kernels: dict[tuple[str, str], list[list]] = {}
    for rnd in range(args.rounds):
        for label, tree in trees.items():
            demo_cache = None
            for part in parts:
                if part == 'warm-user':
                    cell = f'{warm_run(tree, None, args.repeat):.4f} CPU'
                elif part == 'warm':
                    if demo_cache is None:
                        demo_cache = tempfile.mkdtemp(prefix='bench_compile_cache_')
                        compile_part(tree, 'demo', demo_cache, args.jobs)
                    cell = f'{warm_run(tree, demo_cache, args.repeat):.3f} CPU'
                else:
                    cache = tempfile.mkdtemp(prefix='bench_compile_cache_')
                    wall, cpus, rows = compile_part(tree, part, cache, args.jobs)
                    kernels[(label, part)] = rows
                    if part == 'demo':
                        demo_cache = cache
                    elif not args.keep:
                        shutil.rmtree(cache, ignore_errors=True)
                    cell = f'{wall:.0f} wall, CPU {" + ".join(f"{c:.0f}" for c in cpus)}'
                results.setdefault((label, part), []).append(cell)
                print(f'round {rnd + 1} {label:>12} {part:>10}: {cell}   load {os.getloadavg()[0]:.1f}', flush=True)
            if demo_cache is not None and not args.keep:
                shutil.rmtree(demo_cache, ignore_errors=True)
    print('\n| tree | part | seconds (compiles: wall, CPU per child process; warm: CPU of a 60 s run) |\n|---|---|---|')
    for (label, part), cells in results.items():
        print(f'| {label} | {part} | {" / ".join(cells)} |')
    print(f'\nload average {" ".join(f"{x:.1f}" for x in os.getloadavg())}, {os.cpu_count()} cores')
    for (label, part), rows in kernels.items():
        print(f'\n{label}, {part}: {len(rows)} compiles, heaviest (CPU seconds without nested compiles / inclusive)')
        for name, sig, total, own, passes in sorted(rows, key=lambda r: -r[3])[: args.top]:
            print(f'  {own:7.1f} {total:7.1f}  {name.removeprefix("evarobot_lowlevel.")} {sig[:70]}  [{passes}]')
    return 0


if __name__ == '__main__':
    sys.exit(main())
