"""The launch file names executables and a parameter file that exist, wherever the package is installed.

The executables are looked up as ROS 2 does (`lib/evarobot_lowlevel/` under an AMENT_PREFIX_PATH entry: a
colcon install) or, for a pip install, next to the interpreter or on PATH.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import runpy
import shutil
import sys
from pathlib import Path

import pytest

from conftest import ROOT

LAUNCH = ROOT / 'launch' / 'evarobot.launch.py'
PACKAGE = 'evarobot_lowlevel'


def _literal(tree: ast.Module, name: str) -> object:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f'{name} not found')


def find_executable(name: str) -> Path | None:
    """A node's executable: `<prefix>/lib/evarobot_lowlevel/<name>` (colcon), else beside python or on PATH."""
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        candidate = Path(prefix) / 'lib' / PACKAGE / name
        if os.access(candidate, os.X_OK):
            return candidate
    beside = Path(sys.executable).parent / name
    if os.access(beside, os.X_OK):
        return beside
    found = shutil.which(name)
    return Path(found) if found else None


def test_launch_names_installed_executables_and_the_shipped_params() -> None:
    tree = ast.parse(LAUNCH.read_text())
    executables = _literal(tree, 'EXECUTABLES')
    nodes = _literal(ast.parse((ROOT / 'setup.py').read_text()), 'NODES')
    assert set(executables) == set(nodes)
    for exe in executables:
        assert find_executable(exe) is not None, exe
    assert "'config' / 'evarobot.yaml'" in LAUNCH.read_text()
    assert (ROOT / 'config' / 'evarobot.yaml').is_file()
    setup = (ROOT / 'setup.py').read_text()
    assert "glob('launch/*.launch.py')" in setup and "glob('config/*.yaml')" in setup


@pytest.mark.skipif(importlib.util.find_spec('launch_ros') is None, reason='launch_ros is not installed')
def test_launch_description_builds() -> None:  # pragma: no cover - only on a full ROS 2 install
    module = runpy.run_path(str(LAUNCH))
    assert module['generate_launch_description']().entities
