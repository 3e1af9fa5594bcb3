"""The package as users install it, started away from the source tree.

* A wheel, installed non-editable into a fresh venv with the ROS wheels (requirements-ros.txt): every
  console script stays up and stops on SIGINT with exit 0 and no traceback; `evarobot run` runs a 2 s
  scenario.
* A real `colcon build` (colcon-core, colcon-ros from PyPI): the ament layout, and a node started from it
  with the shipped parameter file found through the ament index.
* Shutdown: a running lockstep graph of the five node processes, `evarobot run` and `evarobot play --loop`
  get SIGINT or SIGTERM, 10 rounds in each layout (installed and source): no traceback, clean exit codes.

The venv is built once for this module (about a minute: the ROS wheels are large).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT, ros_env
from dds_domains import free_domain

NODES = ('plant_node', 'controller_node', 'estimator_node', 'trajectory_node', 'recorder_node')
IGNORE = shutil.ignore_patterns('.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
                                '.pytest_cache', 'dist')
BAD_OUTPUT = ('Traceback', 'RCLError', 'context is invalid', 'Failed to publish log message')
ROUNDS = int(os.environ.get('EVAROBOT_SHUTDOWN_ROUNDS', '10'))  # per layout; each process gets each signal ROUNDS / 2 times


def _copy_source(dest: Path) -> Path:
    """The source tree without build products (a build must not write into the checkout)."""
    shutil.copytree(ROOT, dest, ignore=IGNORE)
    return dest


def _clean_env(domain: int, **extra: str) -> dict[str, str]:
    """Environment of an installed program: nothing of the test's interpreter or the checkout."""
    env = ros_env(domain, **extra)
    for name in ('PYTHONPATH', 'VIRTUAL_ENV', 'PYTHONHOME'):
        env.pop(name, None)
    env.update(extra)
    return env


class Layout:
    """How to start the nodes and the `evarobot` command in one install."""

    def __init__(self, name: str, cwd: Path, node_cmd, evarobot_cmd: list[str], env_extra: dict[str, str]) -> None:
        self.name, self.cwd, self.node_cmd, self.evarobot_cmd, self.env_extra = name, cwd, node_cmd, evarobot_cmd, env_extra

    def env(self, domain: int) -> dict[str, str]:
        """Environment for a process of this layout on `domain`."""
        return _clean_env(domain, **self.env_extra) if self.name != 'source' else ros_env(domain)


@pytest.fixture(scope='module')
def installed(tmp_path_factory) -> Layout:
    """The wheel installed into a fresh venv (non-editable), with requirements-ros.txt."""
    tmp = tmp_path_factory.mktemp('wheel')
    src = _copy_source(tmp / 'src')
    subprocess.run([PYTHON, '-m', 'pip', 'wheel', '--quiet', '--no-deps', '--wheel-dir', str(tmp / 'dist'), str(src)],
                   check=True, capture_output=True, timeout=600)
    wheel = next((tmp / 'dist').glob('evarobot_lowlevel-*.whl'))
    venv = tmp / 'venv'
    subprocess.run([getattr(sys, '_base_executable', sys.executable), '-m', 'venv', str(venv)], check=True, timeout=300)
    bindir = venv / 'bin'
    proc = subprocess.run([str(bindir / 'python'), '-m', 'pip', 'install', '--quiet', str(wheel), '-r',
                           str(ROOT / 'requirements-ros.txt')], capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run_dir = tmp / 'elsewhere'
    run_dir.mkdir()
    layout = Layout('installed', run_dir, lambda exe: [str(bindir / exe)], [str(bindir / 'evarobot')], {})
    layout.wheel = wheel  # type: ignore[attr-defined]
    layout.python = bindir / 'python'  # type: ignore[attr-defined]
    return layout


def _source_layout(tmp: Path) -> Layout:
    return Layout('source', ROOT, lambda exe: [PYTHON, '-m', 'evarobot_lowlevel.nodes', exe],
                  [PYTHON, '-m', 'evarobot_lowlevel'], {})


def test_every_package_is_in_the_wheel(installed: Layout) -> None:
    """Each folder of .py files under evarobot_lowlevel/ is a package, and the wheel holds all of them."""
    names = set(zipfile.ZipFile(installed.wheel).namelist())  # type: ignore[attr-defined]
    for folder in sorted({p.parent for p in (ROOT / 'evarobot_lowlevel').rglob('*.py')}):
        rel = folder.relative_to(ROOT).as_posix()
        assert (folder / '__init__.py').is_file(), f'{rel} has no __init__.py'
        for py in folder.glob('*.py'):
            assert f'{rel}/{py.name}' in names, f'{rel}/{py.name} missing from the wheel'
    for data in ('share/evarobot_lowlevel/package.xml', 'share/evarobot_lowlevel/config/evarobot.yaml',
                 'share/evarobot_lowlevel/launch/evarobot.launch.py', 'share/evarobot_lowlevel/rviz/evarobot.rviz',
                 'share/evarobot_lowlevel/foxglove/evarobot.json',
                 'share/ament_index/resource_index/packages/evarobot_lowlevel'):
        assert any(n.endswith(data) for n in names), data


def _start(cmd: list[str], cwd: Path, env: dict[str, str], log: Path) -> subprocess.Popen:
    out = open(log, 'w')  # noqa: SIM115 - closed when the process ends
    return subprocess.Popen(cmd, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def _wait_for(logs: dict[str, Path], needles: dict[str, str], procs: dict[str, subprocess.Popen], timeout: float) -> None:
    """Wait until each process's log shows its needle (and none has ended)."""
    end = time.monotonic() + timeout
    waiting = dict(needles)
    while waiting and time.monotonic() < end:
        for name in list(waiting):
            if waiting[name] in logs[name].read_text():
                del waiting[name]
            elif procs[name].poll() is not None:
                raise AssertionError(f'{name} ended at start-up: {logs[name].read_text()[-2000:]}')
        time.sleep(0.05)
    assert not waiting, {n: logs[n].read_text()[-1000:] for n in waiting}


def test_console_scripts_stay_up_and_stop_on_sigint(installed: Layout, tmp_path: Path) -> None:
    """Every node console script of the wheel, away from the source tree: up, then SIGINT → exit 0, no traceback."""
    env = installed.env(free_domain())
    where = subprocess.run([str(installed.python), '-c', 'import evarobot_lowlevel; print(evarobot_lowlevel.__file__)'],  # type: ignore[attr-defined]
                           cwd=installed.cwd, env=env, capture_output=True, text=True, check=True).stdout
    assert str(ROOT) not in where and 'site-packages' in where, where
    procs, logs = {}, {}
    for exe in NODES:
        logs[exe] = tmp_path / f'{exe}.log'
        extra = ['--ros-args', '-p', f'bag_path:={tmp_path / "bag"}'] if exe == 'recorder_node' else []
        procs[exe] = _start(installed.node_cmd(exe) + extra, installed.cwd, env, logs[exe])
    try:
        _wait_for(logs, {'recorder_node': 'recording'}, procs, 90)
        time.sleep(3.0)  # every node has had the time to import and build (or to crash)
        for exe, proc in procs.items():
            assert proc.poll() is None, (exe, logs[exe].read_text()[-2000:])
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        codes = {exe: proc.wait(timeout=30) for exe, proc in procs.items()}
    for exe, code in codes.items():
        text = logs[exe].read_text()
        assert code == 0, (exe, code, text[-2000:])
        assert not any(bad in text for bad in BAD_OUTPUT), (exe, text[-2000:])


def test_evarobot_run_from_the_installed_wheel(installed: Layout, tmp_path: Path) -> None:
    """`evarobot run` for a 2 s scenario from the venv, away from the source tree."""
    out = tmp_path / 'run.json'
    # A hang guard, not a speed target: the first run in a fresh venv compiles every kernel it reaches
    # (measured 74 s with gmm_solve compiled once, 244 s when it was inlined at every call site; README
    # Known limits).
    proc = subprocess.run([*installed.evarobot_cmd, 'run', '--duration', '2', '--quiet', '--json', str(out)],
                          cwd=installed.cwd, env=installed.env(free_domain()), capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    import json

    robot = json.loads(out.read_text())['robots'][0]
    assert robot['steps'] == 2000 and robot['timeouts'] == 0


def test_colcon_build_gives_the_ament_layout_and_a_node_starts(tmp_path: Path) -> None:
    """A real `colcon build` (no --symlink-install) of the package in a workspace."""
    pytest.importorskip('colcon_core')
    pytest.importorskip('colcon_ros')
    ws = tmp_path / 'ws'
    _copy_source(ws / 'src' / 'evarobot_lowlevel')
    colcon = [PYTHON, '-c', 'import sys; from colcon_core.command import main; sys.exit(main())']
    proc = subprocess.run([*colcon, 'build', '--event-handlers', 'console_direct-'], cwd=ws, capture_output=True,
                          text=True, timeout=600, env=_clean_env(free_domain()))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    prefix = ws / 'install' / 'evarobot_lowlevel'
    for exe in (*NODES, 'evarobot'):
        assert os.access(prefix / 'lib' / 'evarobot_lowlevel' / exe, os.X_OK), exe
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'evarobot_lowlevel').is_file()
    share = prefix / 'share' / 'evarobot_lowlevel'
    for rel in ('package.xml', 'config/evarobot.yaml', 'launch/evarobot.launch.py', 'rviz/evarobot.rviz',
                'foxglove/evarobot.json'):
        assert (share / rel).is_file(), rel
    site = next(prefix.glob('lib/python3*/site-packages'))
    assert (site / 'evarobot_lowlevel' / 'nodes' / '__init__.py').is_file()
    # As after `source install/setup.bash`: the prefix on AMENT_PREFIX_PATH, its site-packages on PYTHONPATH.
    env = _clean_env(free_domain(), AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    find = ('from ament_index_python.packages import get_package_prefix, get_package_share_directory; '
            'import evarobot_lowlevel; print(get_package_prefix("evarobot_lowlevel")); '
            'print(get_package_share_directory("evarobot_lowlevel")); print(evarobot_lowlevel.__file__)')
    found = subprocess.run([PYTHON, '-c', find], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    assert found.stdout.split() == [str(prefix), str(share), str(site / 'evarobot_lowlevel' / '__init__.py')]
    log = tmp_path / 'plant.log'
    proc = _start([str(prefix / 'lib' / 'evarobot_lowlevel' / 'plant_node'), '--ros-args', '--params-file',
                   str(share / 'config' / 'evarobot.yaml'), '-p', 'wait_for_subscribers:=0', '-p', 'sim.duration_s:=0.5'],
                  tmp_path, env, log)
    try:
        _wait_for({'plant': log}, {'plant': 'started in lockstep mode'}, {'plant': proc}, 60)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=30)
    assert code == 0 and not any(bad in log.read_text() for bad in BAD_OUTPUT), log.read_text()[-2000:]


# ---- shutdown ---------------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def small_bag(tmp_path_factory) -> Path:
    """A 1 s offline bag for `evarobot play`."""
    bag = tmp_path_factory.mktemp('playbag') / 'bag'
    subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', 'sim', '--duration', '1', '--bag', str(bag)], cwd=ROOT,
                   check=True, capture_output=True, timeout=120)
    return bag


def _shutdown_rounds(layout: Layout, tmp: Path, bag: Path) -> None:
    """ROUNDS rounds: start the graph, `run` and `play`; once all are busy, signal them; check every exit.

    In each round half of the processes get SIGINT and the others SIGTERM, swapped in the next round, so
    every process gets each signal ROUNDS / 2 times.
    """
    from test_nodes_harness import params_file

    d_graph, d_run, d_play = free_domain(), free_domain(), free_domain()
    graph = {'sim.duration_s': 600.0, 'use_sim_time': True}
    failures = []
    for rnd in range(ROUNDS):
        folder = tmp / f'round{rnd}'
        folder.mkdir()
        procs, logs = {}, {}
        for exe in NODES:
            values = dict(graph)
            if exe == 'plant_node':
                values['wait_for_subscribers'] = 4
            if exe == 'recorder_node':
                values['bag_path'] = str(folder / 'bag')
            logs[exe] = folder / f'{exe}.log'
            procs[exe] = _start(layout.node_cmd(exe) + ['--ros-args', '--params-file',
                                                        str(params_file(folder / f'{exe}.yaml', values))],
                                layout.cwd, layout.env(d_graph), logs[exe])
        logs['run'] = folder / 'run.log'
        procs['run'] = _start([*layout.evarobot_cmd, 'run', '--duration', '600', '--bag', str(folder / 'runbag')],
                              layout.cwd, layout.env(d_run), logs['run'])
        logs['play'] = folder / 'play.log'
        procs['play'] = _start([*layout.evarobot_cmd, 'play', str(bag), '--loop'], layout.cwd, layout.env(d_play),
                               logs['play'])
        try:
            _wait_for(logs, {'plant_node': 'started in lockstep mode', 'run': 'started in lockstep mode'}, procs, 120)
            time.sleep(1.0 + 0.1 * rnd)  # the graphs are stepping and recording; play is looping
        finally:
            for i, (name, proc) in enumerate(procs.items()):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT if (i + rnd) % 2 == 0 else signal.SIGTERM)
            codes = {}
            for name, proc in procs.items():
                try:
                    codes[name] = proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    codes[name] = 'hung'
        for name, code in codes.items():
            text = logs[name].read_text()
            expected = (130,) if name == 'run' else (0,)  # `evarobot run` reports an interrupted run
            if code not in expected or any(bad in text for bad in BAD_OUTPUT):
                failures.append((rnd, name, code, text[-1500:]))
        shutil.rmtree(folder / 'runbag', ignore_errors=True)
        shutil.rmtree(folder / 'bag', ignore_errors=True)
    assert not failures, failures


def test_shutdown_installed(installed: Layout, small_bag: Path, tmp_path: Path) -> None:
    """Installed layout: 10 rounds of SIGINT/SIGTERM to the node processes, `evarobot run` and `play`."""
    _shutdown_rounds(installed, tmp_path, small_bag)


def test_shutdown_source(small_bag: Path, tmp_path: Path) -> None:
    """Source layout (python -m from the checkout): the same 10 rounds."""
    _shutdown_rounds(_source_layout(tmp_path), tmp_path, small_bag)


# ---- package.xml --------------------------------------------------------------------------------------
ROSDEP_KEYS = {  # top-level module -> rosdep key
    'numpy': 'python3-numpy', 'yaml': 'python3-yaml', 'ruamel': 'python3-ruamel.yaml',
    'matplotlib': 'python3-matplotlib', 'numba': 'python3-numba', 'rosbags': 'python3-rosbags-pip',
}
OPTIONAL = {'lz4', 'compression', 'backports',  # tried in turn by the mcap salvage; none is required
            'dask', 'distributed', 'pyarrow'}  # the `study` extra, imported only by `evarobot study`


def _imported_modules(folders: list[Path]) -> set[str]:
    import ast

    found: set[str] = set()
    for folder in folders:
        for py in folder.rglob('*.py'):
            for node in ast.walk(ast.parse(py.read_text())):
                if isinstance(node, ast.Import):
                    found.update(alias.name.split('.')[0] for alias in node.names)
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    found.add(node.module.split('.')[0])
    return found


def test_package_xml_declares_every_import() -> None:
    """Each third-party module the package or its launch file imports has an exec_depend (rosdep key)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / 'package.xml').getroot()
    execs = {e.text for e in root.iter('exec_depend')}
    tests = {e.text for e in root.iter('test_depend')}
    modules = _imported_modules([ROOT / 'evarobot_lowlevel', ROOT / 'launch'])
    third_party = modules - set(sys.stdlib_module_names) - {'evarobot_lowlevel', '__future__'} - OPTIONAL
    missing = {m for m in third_party if ROSDEP_KEYS.get(m, m) not in execs}
    assert not missing, missing
    assert not [t for t in tests if t.startswith('ament_')], tests  # no test uses the ament linters
    used_by_tests = _imported_modules([ROOT / 'test'])
    assert 'scipy' in used_by_tests and 'python3-scipy' in tests
