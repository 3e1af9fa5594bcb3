"""The live graph's estimator reports the clamp as the offline paths do: estimator/inertia's m is robot mass +
payload_mass on every row of `evarobot run`'s bag, with the payload estimate below 0 for much of the run."""

from __future__ import annotations

from dds_domains import free_domain

from pathlib import Path

import pytest

from conftest import evarobot
from test_payload_clamp import RUN, assert_consistent

pytest.importorskip('rclpy')


@pytest.mark.timeout(400)
def test_live_estimator_inertia_agrees_with_payload_mass(tmp_path: Path) -> None:
    live = tmp_path / 'live'
    res = evarobot('run', *RUN, '--quiet', '--bag', live, domain=free_domain(), timeout=360)
    assert res.returncode == 0, res.stderr
    assert_consistent(live, rows=290)  # the live estimator publishes from its first matched sample on
