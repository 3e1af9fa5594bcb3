"""`evarobot run --json` reports the excitation's active seconds per robot, as `evarobot sim` does."""

from __future__ import annotations

from dds_domains import free_domain

import json
from pathlib import Path

import pytest

from conftest import evarobot

pytest.importorskip('rclpy')

DURATION_S = 3.0


def robot_summary(tmp_path: Path, mode: str) -> dict:
    """The one robot's summary of a short run with trajectory.excitation `mode`."""
    out = tmp_path / f'{mode}.json'
    res = evarobot('run', '--duration', DURATION_S, '--quiet', '--set', f'trajectory.excitation={mode}',
                   '--json', out, domain=free_domain(), timeout=300)
    assert res.returncode == 0, res.stderr
    (robot,) = json.loads(out.read_text())['robots']
    return robot


@pytest.mark.timeout(400)
def test_excitation_active_s_in_the_run_summary(tmp_path: Path) -> None:
    always = robot_summary(tmp_path, 'always')
    assert always['excitation'] == 'always'
    # always: the gate is 1 on every control period the trajectory node publishes for
    assert DURATION_S - 0.05 <= always['excitation_active_s'] <= DURATION_S + 0.5, always
    off = robot_summary(tmp_path, 'off')
    assert off['excitation'] == 'off' and off['excitation_active_s'] == 0.0, off
