"""SimLog → serialized contract messages, vectorised: one (N, size) uint8 array per fixed-layout topic."""

from __future__ import annotations


import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.interfaces import contract, layouts, view
from evarobot_lowlevel.interfaces.cdr import Bytes2D, stamp_fields
from evarobot_lowlevel.sim.output.common import (Int64s, Times, estimate_diagnostics, feedforward_of,
                                                 odom_covariances, quaternion_zw, robot_of, times, view_times)
from evarobot_lowlevel.sim.log import EstimateLog, SimLog

Series = dict[str, tuple[Int64s, 'Bytes2D | Sequence[bytes]']]


def _odometry(t_ns: Int64s, state: NDArray[np.float64],
              covariances: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None) -> Bytes2D:
    """nav_msgs/Odometry rows of (x, y, yaw, v, w), with (pose, twist) covariances (N, 36) or zeros."""
    qz, qw = quaternion_zw(state[:, 2])
    pose_cov, twist_cov = covariances if covariances is not None else (0.0, 0.0)
    return layouts.odometry(contract.ODOM_FRAME, contract.BASE_FRAME).encode(len(t_ns), {
        **stamp_fields('header.stamp', t_ns),
        'pose.pose.position.x': state[:, 0], 'pose.pose.position.y': state[:, 1], 'pose.pose.position.z': 0.0,
        'pose.pose.orientation.x': 0.0, 'pose.pose.orientation.y': 0.0,
        'pose.pose.orientation.z': qz, 'pose.pose.orientation.w': qw,
        'pose.covariance': pose_cov,
        'twist.twist.linear.x': state[:, 3], 'twist.twist.linear.y': 0.0, 'twist.twist.linear.z': 0.0,
        'twist.twist.angular.x': 0.0, 'twist.twist.angular.y': 0.0, 'twist.twist.angular.z': state[:, 4],
        'twist.covariance': twist_cov,
    })


def _twist(t_ns: Int64s, v: NDArray[np.float64], w: NDArray[np.float64]) -> Bytes2D:
    return layouts.twist_stamped(contract.BASE_FRAME).encode(len(t_ns), {
        **stamp_fields('header.stamp', t_ns),
        'twist.linear.x': v, 'twist.linear.y': 0.0, 'twist.linear.z': 0.0,
        'twist.angular.x': 0.0, 'twist.angular.y': 0.0, 'twist.angular.z': w,
    })


def _inertia(t_ns: Int64s, m: NDArray[np.float64], com_x: NDArray[np.float64], izz: NDArray[np.float64]) -> Bytes2D:
    zeros = {f'inertia.{n}': 0.0 for n in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz')}
    return layouts.inertia_stamped(contract.BASE_FRAME).encode(len(t_ns), {
        **stamp_fields('header.stamp', t_ns), 'inertia.m': m,
        'inertia.com.x': com_x, 'inertia.com.y': 0.0, 'inertia.com.z': 0.0, **zeros, 'inertia.izz': izz,
    })


def joint_states_stamps(js: NDArray[np.float64]) -> tuple[Int64s, Int64s]:
    """Header stamps (ns) of sampled joint_states rows, and their bag times: the stamps, but never before
    0 (a jittered first stamp can be; MCAP log times are unsigned)."""
    from evarobot_lowlevel.sim import kernel as sk

    stamps = np.rint(js[:, sk.J_STAMP] * 1e9).astype(np.int64)
    return stamps, np.maximum(stamps, 0)


def _joint_states(log: SimLog, step: Int64s) -> tuple[Int64s, Bytes2D]:
    """joint_states as published: every step, or the sampled rows of log.joint_states (bag time = stamp,
    from 0 on; effort empty when joint_states.effort is false)."""
    js = log.joint_states
    if js is None:
        return step, layouts.joint_state('', contract.JOINT_NAMES, 2, 2, 2).encode(len(step), {
            **stamp_fields('header.stamp', step),
            'position': log.joint_pos_rad, 'velocity': log.joint_vel_rad_s, 'effort': log.joint_effort_nm,
        })
    from evarobot_lowlevel.sim import kernel as sk

    stamps, bag_ns = joint_states_stamps(js)
    effort = bool(log.scenario.get('joint_states.effort', True))
    cols = {**stamp_fields('header.stamp', stamps), 'position': js[:, sk.J_POS:sk.J_POS + 2],
            'velocity': js[:, sk.J_VEL:sk.J_VEL + 2]}
    cols['effort'] = js[:, sk.J_EFF:sk.J_EFF + 2] if effort else np.zeros((len(stamps), 0))
    return bag_ns, layouts.joint_state('', contract.JOINT_NAMES, 2, 2, 2 if effort else 0).encode(len(stamps), cols)


def encode(log: SimLog, tm: Times | None = None) -> Series:
    """Every contract topic of `log`: topic → (bag times in ns, serialized messages)."""
    tm = tm or times(log)
    n = len(tm.step_ns)
    step, slow = tm.step_ns, tm.slow_ns
    rows = tm.slow_rows
    est = log.estimates
    out: Series = {}
    out['/clock'] = (step, layouts.clock().encode(n, stamp_fields('clock', step)))
    out['/cmd_vel'] = (step, _twist(step, log.cmd_vel[:, 0], log.cmd_vel[:, 1]))
    out['/joint_states'] = _joint_states(log, step)
    out['/odom'] = (slow, _odometry(slow, log.odom[rows], odom_covariances(log, rows)))
    out['/ground_truth'] = (slow, _odometry(slow, log.true_state[rows]))
    out['/wheel_voltage'] = (step, layouts.float64_multi_array([('wheel', 2, 2)], 0, 2).encode(n, {'data': log.voltage_v}))
    qz, qw = quaternion_zw(log.ref_pose[rows, 2])
    out['/reference/pose'] = (slow, layouts.pose_stamped(contract.ODOM_FRAME).encode(len(slow), {
        **stamp_fields('header.stamp', slow),
        'pose.position.x': log.ref_pose[rows, 0], 'pose.position.y': log.ref_pose[rows, 1], 'pose.position.z': 0.0,
        'pose.orientation.x': 0.0, 'pose.orientation.y': 0.0, 'pose.orientation.z': qz, 'pose.orientation.w': qw,
    }))
    truth = log.true_inertia
    out['/plant/true_inertia'] = (tm.inertia_ns, _inertia(
        tm.inertia_ns, np.array([e.mass_kg for e in truth]), np.array([e.com_x_m for e in truth]),
        np.array([e.inertia_kg_m2 for e in truth])))
    out.update(estimate_topics(est, tm.estimate_ns, tm.diag_ns, tm.diag_rows, feedforward_of(log)))
    out.update(view_topics(log, tm))
    return out


def view_topics(log: SimLog, tm: Times) -> Series:
    """/tf at the /odom samples (odometry pose, wheel joint positions), /robot_description and /tf_static (the
    URDF's fixed joints) once at the start (interfaces/view.py)."""
    from evarobot_lowlevel.description.urdf import robot_urdf

    robot, payload = robot_of(log)
    tf_ns, description_ns = view_times(tm)
    rows = tm.slow_rows
    urdf = robot_urdf(robot, payload)
    fixed = view.fixed_joints(urdf) or []
    return {
        '/tf': (tf_ns, view.tf_messages(tf_ns, np.column_stack([log.odom[rows, :2], *quaternion_zw(log.odom[rows, 2])]),
                                        log.joint_pos_rad[rows], robot.wheel_separation_m, robot.wheel_radius_m)),
        '/robot_description': (description_ns, [view.description_message(urdf)] * len(description_ns)),
        '/tf_static': (description_ns, [view.tf_static_message(fixed, int(t)) for t in description_ns]),
    }


def estimate_topics(est: EstimateLog, est_ns: Int64s, diag_ns: Int64s, diag_rows: NDArray[np.intp],
                    feedforward: str | None = None) -> Series:
    """The estimator's topics (/estimator/*, /diagnostics) of estimate rows stamped `est_ns` (and the
    controller's feedforward mode in /diagnostics when given)."""
    return {
        '/estimator/inertia': (est_ns, _inertia(est_ns, est.mass_kg, -np.asarray(est.d_m), est.inertia_kg_m2)),
        '/estimator/payload_mass': (est_ns, layouts.float64().encode(len(est_ns), {'data': est.payload_kg})),
        '/estimator/prediction_error': (est_ns, _twist(est_ns, est.e_v, est.e_w)),
        '/diagnostics': (diag_ns, estimate_diagnostics(est, diag_ns, diag_rows, feedforward)),
    }
