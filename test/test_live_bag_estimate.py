"""A bag recorded by the live graph, with a payload change in it: `evarobot estimate` of that bag gives the
live estimator's estimates again, the same to the rounding of one call site, before and after the change."""

from __future__ import annotations

from dds_domains import free_domain

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evarobot_lowlevel.bag.reader import read_bag

from test_nodes_harness import dds_env

pytest.importorskip('rclpy')

EVAROBOT = [sys.executable, '-m', 'evarobot_lowlevel']
RTOL = 1e-9  # the same kernels on the same inputs in the same order


@pytest.mark.timeout(600)
def test_estimate_of_a_live_bag_with_a_change_is_the_live_estimate(tmp_path: Path) -> None:
    live, again = tmp_path / 'live', tmp_path / 'again'
    run = subprocess.run([*EVAROBOT, 'run', '--duration', '16', '--seed', '11', '--payload-change', '8:6', '--quiet',
                          '--bag', str(live), '--json', str(tmp_path / 'run.json')],
                         env=dds_env(free_domain()), capture_output=True, text=True, timeout=400)
    assert run.returncode == 0, run.stderr
    robot = json.loads((tmp_path / 'run.json').read_text())['robots'][0]
    assert robot['estimator_lost'] == {'joint_states': 0, 'wheel_voltage': 0, 'cmd_vel': 0, 'cmd_vel_unstamped': 0}
    res = subprocess.run([*EVAROBOT, 'estimate', str(live), '--out', str(again)], env=dds_env(free_domain()),
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    topic = '/estimator/inertia'
    old, new = read_bag(live, [topic]).topics[topic], read_bag(again, [topic]).topics[topic]
    # The first estimate is the prior, stamped with the first sample the estimator used: the live one can
    # begin at the second joint_states (1 ms), the bag's first one having come before it matched.
    assert old.t_ns[0] in (new.t_ns[0], new.t_ns[0] + 1_000_000), (old.t_ns[:2], new.t_ns[:2])
    np.testing.assert_array_equal(new.t_ns[1:], old.t_ns[1:])
    for col in ('m', 'com_x', 'izz'):
        np.testing.assert_allclose(new.cols[col], old.cols[col], rtol=RTOL, atol=1e-12, err_msg=col)
    # the change is in it: the plant's truth went 13.4 -> 19.4 kg at 8 s, and the estimate moved with it
    # (early in a run a change is found late: on this seed 2.9 kg of the 6 at 16 s, offline alike)
    truth = read_bag(live, ['/plant/true_inertia']).topics['/plant/true_inertia']
    assert truth.cols['m'][0] == pytest.approx(13.402) and truth.cols['m'][-1] == pytest.approx(19.402), truth.cols
    before, after = old.cols['m'][old.t_ns < 8_000_000_000][-1], old.cols['m'][-1]
    assert after - before > 1.5, (before, after)
