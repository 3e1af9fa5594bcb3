"""Shared test helpers: subprocess environment with DDS kept on this machine."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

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
    return ros_env(101)
