"""Shared test helpers: subprocess environment with DDS kept on this machine."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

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
