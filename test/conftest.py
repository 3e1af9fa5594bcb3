"""Shared test helpers: subprocess environment with DDS kept on this machine."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dds_domains import free_domain, release_all

# A shell that starts us in the background (CI runners, `cmd &`) ignores SIGINT, and an ignored signal
# is inherited by every child: the Ctrl-C tests would then test nothing. A Python-level handler is
# reset to the default in exec'd children, so installing it here gives them a normal SIGINT.
signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable


def ros_env(domain_id: int, **extra: str) -> dict[str, str]:
    """Environment for a child process: localhost-only discovery on its own domain."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.update(extra)
    return env


@pytest.fixture
def cli_env() -> dict[str, str]:
    """Environment for `python -m evarobot_lowlevel` subprocesses."""
    return ros_env(free_domain())


def evarobot(*args: object, domain: int, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """Run `python -m evarobot_lowlevel ARGS` as a user would, on its own DDS domain."""
    return subprocess.run([PYTHON, '-m', 'evarobot_lowlevel', *map(str, args)], cwd=ROOT, env=ros_env(domain),
                          capture_output=True, text=True, timeout=timeout)


def wait_for_partial(folder: Path, name: str, min_bytes: int, proc: subprocess.Popen, timeout_s: float) -> bool:
    """Wait until the storage file of `name`.partial-*/ in `folder` (an atomic bag write) has grown."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        files = [f for f in folder.glob(f'{name}.partial-*/{name}/*') if f.suffix in ('.mcap', '.db3')]
        if files and files[0].stat().st_size > min_bytes:
            return True
        time.sleep(0.005)
    return False


@pytest.fixture(autouse=True)
def _release_domains():
    """Every DDS domain a test took is free again after it."""
    yield
    release_all()


# The kernels the tests reach, one child process each, compiled side by side (numba compiles a kernel in
# one thread): batch mode, the offline loop (one kernel for both estimator modes), and what every node
# warms at its start (nodes/warm.py). A kernel two parts call (plant, PI, reference) is compiled by each
# part that reaches it before the other has cached it.
_SHORT = """
from evarobot_lowlevel.sim.params import Scenario
short = Scenario().with_overrides({'sim.duration_s': 0.05})
"""
WARM_UP_PARTS = {  # the longest first
    'batch': _SHORT + 'from evarobot_lowlevel.sim.batch import simulate_batch\nsimulate_batch([short, short])\n',
    'offline': _SHORT + 'from evarobot_lowlevel.sim.run import simulate\nsimulate(short)\n',
    'nodes': _SHORT + 'from evarobot_lowlevel.nodes.warm import warm_kernels\nwarm_kernels(short)\n',
}

# Test tiers. `make test` runs the fast tier (no mark); `make test-all` runs every tier.
#   ros:       starts rclpy nodes or a DDS graph (subprocess or in process)
#   slow:      takes minutes (a demo, an empty numba cache)
#   packaging: builds a wheel, a venv or a colcon workspace
# A file not in TIERS is `ros` when its source matches ROS_HINT (it starts nodes), else fast: a new test
# file gets a tier without editing it or this table.
TIERS: dict[str, tuple[str, ...]] = {
    'test_packaging.py': ('packaging', 'slow'),
    'test_launch.py': ('packaging', 'ros'),
    'test_demo.py': ('ros', 'slow'),
    'test_run_cold_cache.py': ('ros', 'slow'),
    'test_node_start_signal.py': ('ros', 'slow'),
    'test_bag_play.py': ('ros',),
    'test_bag_recover.py': ('ros',),
    'test_cli_split.py': ('ros',),
    'test_estimator_silence.py': ('ros',),
    'test_node_params.py': ('ros',),
    'test_node_stop_watchdog.py': ('ros',),
    'test_realtime.py': ('ros',),
    'test_robust_nodes.py': ('ros',),
    'test_run_other_graph.py': ('ros',),
    'test_run_stalled_nodes.py': ('ros',),
    'test_sensors_graph.py': ('ros',),
    'test_teleop.py': ('ros',),
    # fast although their source names nodes: a DDS-free environment helper, refusals before any graph
    'test_sim_bag_feedforward.py': (),
    'test_cli_outputs.py': (),
    'test_params.py': (),
    'test_robust_diagnostics.py': (),
    'test_first_run.py': (),
    'test_docs.py': (),
    'test_tiers.py': (),
}
TIER_PREFIXES = {'test_nodes_': ('ros',), 'test_run_': ('ros',), 'test_attack_live': ('ros',)}
ROS_HINT = re.compile(r'^\s*(import rclpy\s*$|from rclpy import|from test_nodes_harness import|'
                      r'from evarobot_lowlevel\.nodes|import launch_ros)|rclpy\.init\(|[\'"]run[\'"],', re.M)
MARKS = {'ros': 'starts rclpy nodes or a DDS graph',
         'slow': 'takes minutes: a demo, an empty numba cache, a build',
         'packaging': 'builds a wheel, a venv or a colcon workspace'}
WARM_UP_TIMEOUT_S = 1800
# The default timeout (setup.cfg, 600 s) is raised for tiers that build venvs or compile from an empty cache.
TIER_TIMEOUT_S = {'slow': 1800, 'packaging': 1800}
WARM_UP_TICK_S = 30


def tiers_of(path: Path) -> tuple[str, ...]:
    """The tier marks of a test file: from TIERS, its name's prefix, or what its source imports."""
    if path.name in TIERS:
        return TIERS[path.name]
    for prefix, marks in TIER_PREFIXES.items():
        if path.name.startswith(prefix):
            return marks
    try:
        source = path.read_text(encoding='utf-8')
    except OSError:
        return ()
    return ('ros',) if ROS_HINT.search(source) else ()


# Files that start processes of their own and need no compiled kernel in them.
NO_KERNELS = {'test_first_run.py', 'test_docs.py', 'test_tiers.py'}


def needs_kernels(path: Path) -> bool:
    """Whether a test file's tests want the kernels compiled first: every tier but the fast one, and fast
    tests that start processes of their own (which must not compile inside their timeouts)."""
    if path.name in NO_KERNELS:
        return False
    if tiers_of(path):
        return True
    try:
        return 'subprocess' in path.read_text(encoding='utf-8')
    except OSError:
        return False


def pytest_configure(config: pytest.Config) -> None:
    """Register the tier marks (the suite runs with --strict-markers)."""
    for name, what in MARKS.items():
        config.addinivalue_line('markers', f'{name}: {what}')
    if not config.pluginmanager.hasplugin('timeout'):  # keep @pytest.mark.timeout valid without the plugin
        config.addinivalue_line('markers', 'timeout(seconds): needs pytest-timeout (requirements-dev.txt)')


def pytest_report_header(config: pytest.Config) -> str | None:
    """Say so when nothing bounds a hanging test."""
    if config.pluginmanager.hasplugin('timeout'):
        return None
    return 'pytest-timeout is not installed: tests have no time limit (pip install -r requirements-dev.txt)'


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Give every test its file's tier marks."""
    marks: dict[Path, tuple[str, ...]] = {}
    for item in items:
        path = Path(str(item.path))
        if path not in marks:
            marks[path] = tiers_of(path)
        for name in marks[path]:
            item.add_marker(getattr(pytest.mark, name))
        longest = max((TIER_TIMEOUT_S.get(name, 0) for name in marks[path]), default=0)
        if longest and item.get_closest_marker('timeout') is None:  # a build or a cold compile: more than 600 s
            item.add_marker(pytest.mark.timeout(longest))


def warm_up(say, parts: dict[str, str] | None = None, jobs: int | None = None) -> bool:
    """Compile `parts` (default WARM_UP_PARTS) side by side (`first_run.run_side_by_side`), with a line
    every WARM_UP_TICK_S seconds while it lasts; whether every part finished."""
    from evarobot_lowlevel.first_run import run_side_by_side

    parts = dict(WARM_UP_PARTS if parts is None else parts)
    said = []

    def tick(running: list[str], done: int, elapsed: float) -> None:
        say(f'compiling the numba kernels for the tests ({", ".join(running)}; {done} of {len(parts)} done), '
            f'{elapsed:.0f} s so far ...')
        said.append(elapsed)

    start = time.monotonic()
    try:
        failed = run_side_by_side(parts, jobs, tick, WARM_UP_TICK_S, WARM_UP_TIMEOUT_S, cwd=ROOT)
    except TimeoutError:
        say(f'compiling the kernels took over {WARM_UP_TIMEOUT_S} s: going on without')
        return False
    if failed:
        say('warming the kernels failed (the tests will say why): '
            + '; '.join(f'{name}: {line}' for name, line in failed))
    elif said:
        say(f'kernels compiled in {time.monotonic() - start:.0f} s')
    return not failed


def _files_named(config: pytest.Config) -> set[Path]:
    """The test files the command line names (folders searched), before any -m or -k selection."""
    files: set[Path] = set()
    for arg in config.args:
        path = Path(config.invocation_params.dir, arg.split('::', 1)[0])
        if path.is_dir():
            files.update(path.rglob('test_*.py'))
        elif path.suffix == '.py':
            files.add(path)
    return files


def _say(config: pytest.Config):
    reporter = config.pluginmanager.get_plugin('terminalreporter')
    return reporter.write_line if reporter is not None else print


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session: pytest.Session) -> None:
    """Under pytest-xdist (`-n N`), the controller compiles before its workers start, for the files named on
    the command line (it collects no tests itself), and the workers compile nothing."""
    config = session.config
    if hasattr(config, 'workerinput') or not getattr(config.option, 'numprocesses', None):
        return
    if config.option.collectonly or not any(needs_kernels(path) for path in _files_named(config)):
        return
    warm_up(_say(config))


@pytest.hookimpl(tryfirst=True)
def pytest_runtestloop(session: pytest.Session) -> None:
    """Compile the numba kernels once, before the first test, when a selected test needs them (a cold
    cache on a loaded machine takes minutes; later processes load them from the cache). Outside every
    test's timeout; a selection that needs none (most of the fast tier) compiles nothing."""
    config = session.config
    if config.option.collectonly or hasattr(config, 'workerinput'):  # an xdist worker: its controller did
        return
    if not any(needs_kernels(path) for path in {Path(str(item.path)) for item in session.items}):
        return
    warm_up(_say(config))


def candidate_sums(overrides: dict[str, object], seed: int) -> tuple:
    """A v-equation state whose candidate sums hold 200 random blocks (z, phi, y), for the solver tests.

    Returns (rc, es, z, phi, y); the old estimate and its covariance are the caller's to set.
    """
    import numpy as np

    from evarobot_lowlevel.estimation.robust import layout as rl
    from evarobot_lowlevel.estimation.estimator import EstimatorState
    from evarobot_lowlevel.sim.params import Scenario

    rng = np.random.default_rng(seed)
    sc = Scenario().with_overrides(overrides)
    st = EstimatorState(sc.estimator, sc.estimator_model())
    rc, es = st.rc, st.eq_v
    z = rng.standard_normal((200, 3))
    phi = z + 0.3 * rng.standard_normal((200, 3))
    y = phi @ np.array([-0.1, 0.02, 0.4]) + 0.01 * rng.standard_normal(200)
    es[rl.ES_CSZP : rl.ES_CSZP + 9] = (z.T @ phi).ravel()
    es[rl.ES_CSZY : rl.ES_CSZY + 3] = z.T @ y
    es[rl.ES_CSZZ : rl.ES_CSZZ + 9] = (z.T @ z).ravel()
    return rc, es, z, phi, y
