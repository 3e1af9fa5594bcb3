"""read_estimator_inputs: joint_states and the reference aligned per step, in [left, right] order."""

from __future__ import annotations

import numpy as np
import pytest

from evarobot_lowlevel.sim.output import fast as sim_fast
from evarobot_lowlevel.replay.inputs import read_estimator_inputs
from evarobot_lowlevel.sim.output.synthetic import synthetic_log
from evarobot_lowlevel.bag.writer import write_series
from evarobot_lowlevel.sim.output.write import write_sim_bag
from evarobot_lowlevel.errors import BagError


def test_inputs_from_sim_bag(tmp_path):
    log = synthetic_log(0.5, seed=4)
    write_sim_bag(tmp_path / 'bag', log)
    inp = read_estimator_inputs(tmp_path / 'bag')
    np.testing.assert_array_equal(inp['t_ns'], np.arange(501) * 1_000_000)
    np.testing.assert_array_equal(inp['vel_left'], log.joint_vel_rad_s[:, 0])
    np.testing.assert_array_equal(inp['vel_right'], log.joint_vel_rad_s[:, 1])
    np.testing.assert_array_equal(inp['effort_right'], log.joint_effort_nm[:, 1])
    np.testing.assert_array_equal(inp['v_ref'], log.cmd_vel[:, 0])
    np.testing.assert_array_equal(inp['w_ref'], log.cmd_vel[:, 1])
    assert inp['has_ref'].all()


def test_reference_is_held_and_missing_joint_states_fail(tmp_path):
    log = synthetic_log(0.2, seed=4)
    series = sim_fast.encode(log)
    t_cmd, cmd = series['/cmd_vel']
    held = {'/joint_states': series['/joint_states'], '/cmd_vel': (t_cmd[5::10], cmd[5::10])}
    write_series(tmp_path / 'held', held)
    inp = read_estimator_inputs(tmp_path / 'held')
    assert not inp['has_ref'][:5].any() and inp['has_ref'][5:].all()
    assert inp['v_ref'][14] == log.cmd_vel[5, 0] and inp['v_ref'][15] == log.cmd_vel[15, 0]
    write_series(tmp_path / 'nojs', {'/cmd_vel': series['/cmd_vel']})
    with pytest.raises(BagError, match='no /joint_states'):
        read_estimator_inputs(tmp_path / 'nojs')


@pytest.mark.timeout(60)
def test_an_arrival_timed_command_is_the_reference_from_the_next_sample(tmp_path):
    """A teleop's Twist recorded at bag time t (the newest stamp then, a sample the live estimator has used):
    the reference from the sample after t; a TwistStamped on the graph's clock from the sample at its stamp."""
    from evarobot_lowlevel.interfaces import contract

    log = synthetic_log(0.05, seed=4)
    series = sim_fast.encode(log)
    ts = contract.typestore()
    twist = ts.types['geometry_msgs/msg/Twist']
    vec = ts.types['geometry_msgs/msg/Vector3']
    raw = bytes(ts.serialize_cdr(twist(linear=vec(x=0.4, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.3)),
                                 'geometry_msgs/msg/Twist'))
    t_cmd, cmd = series['/cmd_vel']
    write_series(tmp_path / 'bag', {'/joint_states': series['/joint_states'], '/cmd_vel': (t_cmd[:1], cmd[:1]),
                                    '/cmd_vel_unstamped': (np.array([20_000_000], np.int64), [raw])})
    inp = read_estimator_inputs(tmp_path / 'bag')
    assert inp['has_ref'].all() and inp['v_ref'][0] == log.cmd_vel[0, 0]  # stamp 0 at bag time 0: plant time 0
    assert inp['v_ref'][20] == log.cmd_vel[0, 0] and (inp['v_ref'][21], inp['w_ref'][21]) == (0.4, 0.3)
