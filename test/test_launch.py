"""The launch file names executables and a parameter file that exist (launch_ros is not installable here)."""

from __future__ import annotations

import ast
import importlib.util
import os
import runpy
from pathlib import Path

import pytest

from conftest import ROOT

LAUNCH = ROOT / 'launch' / 'evarobot.launch.py'


def _literal(tree: ast.Module, name: str) -> object:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f'{name} not found')


def test_launch_names_installed_executables_and_the_shipped_params() -> None:
    tree = ast.parse(LAUNCH.read_text())
    executables = _literal(tree, 'EXECUTABLES')
    nodes = _literal(ast.parse((ROOT / 'setup.py').read_text()), 'NODES')
    assert set(executables) == set(nodes)
    bindir = Path(os.path.dirname(os.sys.executable))
    for exe in executables:
        assert (bindir / exe).exists(), exe
    assert "'config' / 'evarobot.yaml'" in LAUNCH.read_text()
    assert (ROOT / 'config' / 'evarobot.yaml').is_file()
    setup = (ROOT / 'setup.py').read_text()
    assert "glob('launch/*.launch.py')" in setup and "glob('config/*.yaml')" in setup


@pytest.mark.skipif(importlib.util.find_spec('launch_ros') is None, reason='launch_ros is not installed')
def test_launch_description_builds() -> None:  # pragma: no cover - only on a full ROS 2 install
    module = runpy.run_path(str(LAUNCH))
    assert module['generate_launch_description']().entities
