"""Shared test helpers: subprocess environment with DDS kept on this machine."""

from __future__ import annotations

import os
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


WARM_UP = """
from evarobot_lowlevel.sim.params import Scenario
from evarobot_lowlevel.sim.run import simulate
from evarobot_lowlevel.sim.batch import simulate_batch
short = Scenario().with_overrides({'sim.duration_s': 0.05})
simulate(short)
simulate(short.with_overrides({'estimator.mode': 'paper'}))
simulate_batch([short, short])
"""


@pytest.fixture(scope='session', autouse=True)
def _compiled_kernels():
    """Compile the numba kernels once, before any test times a subprocess (a cold cache on a loaded
    machine can take minutes); later processes load them from the cache."""
    subprocess.run([PYTHON, '-c', WARM_UP], cwd=ROOT, check=False, capture_output=True)
    yield


def candidate_sums(overrides: dict[str, object], seed: int) -> tuple:
    """A v-equation state whose candidate sums hold 200 random blocks (z, phi, y), for the solver tests.

    Returns (rc, es, z, phi, y); the old estimate and its covariance are the caller's to set.
    """
    import numpy as np

    from evarobot_lowlevel.estimation import robust as rb
    from evarobot_lowlevel.estimation.estimator import EstimatorState
    from evarobot_lowlevel.sim.params import Scenario

    rng = np.random.default_rng(seed)
    sc = Scenario().with_overrides(overrides)
    st = EstimatorState(sc.estimator, sc.estimator_model())
    rc, es = st.rc, st.eq_v
    z = rng.standard_normal((200, 3))
    phi = z + 0.3 * rng.standard_normal((200, 3))
    y = phi @ np.array([-0.1, 0.02, 0.4]) + 0.01 * rng.standard_normal(200)
    es[rb.ES_CSZP : rb.ES_CSZP + 9] = (z.T @ phi).ravel()
    es[rb.ES_CSZY : rb.ES_CSZY + 3] = z.T @ y
    es[rb.ES_CSZZ : rb.ES_CSZZ + 9] = (z.T @ z).ravel()
    return rc, es, z, phi, y
