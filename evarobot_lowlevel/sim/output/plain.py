"""SimLog → contract messages one at a time with typestore dataclasses (reference for the fast path)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from evarobot_lowlevel.interfaces import contract, view
from evarobot_lowlevel.sim.output.common import (Times, diagnostic_message, feedforward_of, header,
                                                 odom_covariances, robot_of, times, view_times)
from evarobot_lowlevel.description.urdf import LEFT_WHEEL_LINK, RIGHT_WHEEL_LINK, robot_urdf
from evarobot_lowlevel.sim.log import SimLog

Builder = Callable[[int], object]


def _types() -> dict[str, type]:
    return contract.typestore().types  # type: ignore[return-value]


def _vec(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> object:
    return _types()['geometry_msgs/msg/Vector3'](x=float(x), y=float(y), z=float(z))


def _pose(x: float, y: float, yaw: float) -> object:
    t = _types()
    return t['geometry_msgs/msg/Pose'](
        position=t['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=0.0),
        orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))),
    )


def twist_stamped(t_ns: int, v: float, w: float) -> object:
    """geometry_msgs/TwistStamped in base_link."""
    t = _types()
    twist = t['geometry_msgs/msg/Twist'](linear=_vec(v), angular=_vec(z=w))
    return t['geometry_msgs/msg/TwistStamped'](header=header(t_ns, contract.BASE_FRAME), twist=twist)


def odometry(t_ns: int, s: np.ndarray, pose_cov: np.ndarray | None = None, twist_cov: np.ndarray | None = None) -> object:
    """nav_msgs/Odometry from one (x, y, yaw, v, w) row, with its 36 pose and twist covariances (zeros if none)."""
    t = _types()
    zeros = np.zeros(36)
    pose = t['geometry_msgs/msg/PoseWithCovariance'](pose=_pose(s[0], s[1], s[2]),
                                                     covariance=zeros if pose_cov is None else pose_cov)
    twist = t['geometry_msgs/msg/TwistWithCovariance'](
        twist=t['geometry_msgs/msg/Twist'](linear=_vec(s[3]), angular=_vec(z=s[4])),
        covariance=zeros if twist_cov is None else twist_cov)
    return t['nav_msgs/msg/Odometry'](header=header(t_ns, contract.ODOM_FRAME), child_frame_id=contract.BASE_FRAME,
                                      pose=pose, twist=twist)


def inertia_stamped(t_ns: int, m: float, com_x: float, izz: float) -> object:
    """geometry_msgs/InertiaStamped in base_link."""
    t = _types()
    inertia = t['geometry_msgs/msg/Inertia'](m=float(m), com=_vec(com_x), ixx=0.0, ixy=0.0, ixz=0.0, iyy=0.0,
                                             iyz=0.0, izz=float(izz))
    return t['geometry_msgs/msg/InertiaStamped'](header=header(t_ns, contract.BASE_FRAME), inertia=inertia)


def tf_message(t_ns: int, x: float, y: float, yaw: float, left_rad: float, right_rad: float,
               wheel_separation_m: float, wheel_radius_m: float) -> object:
    """tf2_msgs/TFMessage: odom -> base_link, and base_link -> each wheel link turned by its joint."""
    t = _types()

    def transform(parent: str, child: str, translation: object, qy: float, qz: float, qw: float) -> object:
        rotation = t['geometry_msgs/msg/Quaternion'](x=0.0, y=float(qy), z=float(qz), w=float(qw))
        return t['geometry_msgs/msg/TransformStamped'](
            header=header(t_ns, parent), child_frame_id=child,
            transform=t['geometry_msgs/msg/Transform'](translation=translation, rotation=rotation))

    half = 0.5 * wheel_separation_m
    return t['tf2_msgs/msg/TFMessage'](transforms=[
        transform(contract.ODOM_FRAME, contract.BASE_FRAME, _vec(x, y), 0.0, np.sin(yaw / 2), np.cos(yaw / 2)),
        transform(contract.BASE_FRAME, LEFT_WHEEL_LINK, _vec(0.0, half, wheel_radius_m), np.sin(left_rad / 2), 0.0,
                  np.cos(left_rad / 2)),
        transform(contract.BASE_FRAME, RIGHT_WHEEL_LINK, _vec(0.0, -half, wheel_radius_m), np.sin(right_rad / 2), 0.0,
                  np.cos(right_rad / 2)),
    ])


def tf_static(t_ns: int, urdf: str) -> object:
    """tf2_msgs/TFMessage of the URDF's fixed joints (interfaces/view.fixed_joints)."""
    t = _types()
    return t['tf2_msgs/msg/TFMessage'](transforms=[
        t['geometry_msgs/msg/TransformStamped'](
            header=header(t_ns, parent), child_frame_id=child,
            transform=t['geometry_msgs/msg/Transform'](translation=_vec(*xyz), rotation=t['geometry_msgs/msg/Quaternion'](
                x=quat[0], y=quat[1], z=quat[2], w=quat[3])))
        for parent, child, xyz, quat in view.fixed_joints(urdf) or []])


def builders(log: SimLog, tm: Times) -> dict[str, tuple[np.ndarray, Builder]]:
    """topic → (bag times in ns, function of the message index building that message)."""
    t = _types()
    step, slow, rows = tm.step_ns, tm.slow_ns, tm.slow_rows
    est, ens = log.estimates, tm.estimate_ns
    feedforward = feedforward_of(log)
    truth = log.true_inertia
    robot, payload = robot_of(log)
    tf_ns, description_ns = view_times(tm)
    pose_cov, twist_cov = odom_covariances(log, rows)
    layout = t['std_msgs/msg/MultiArrayLayout'](
        dim=[t['std_msgs/msg/MultiArrayDimension'](label='wheel', size=2, stride=2)], data_offset=0)
    return {
        '/clock': (step, lambda i: t['rosgraph_msgs/msg/Clock'](clock=header(step[i], '').stamp)),
        '/cmd_vel': (step, lambda i: twist_stamped(step[i], log.cmd_vel[i, 0], log.cmd_vel[i, 1])),
        '/joint_states': (step, lambda i: t['sensor_msgs/msg/JointState'](
            header=header(step[i], ''), name=list(contract.JOINT_NAMES),
            position=np.array(log.joint_pos_rad[i], np.float64), velocity=np.array(log.joint_vel_rad_s[i], np.float64),
            effort=np.array(log.joint_effort_nm[i], np.float64))),
        '/odom': (slow, lambda i: odometry(slow[i], log.odom[rows[i]], pose_cov[i], twist_cov[i])),
        '/ground_truth': (slow, lambda i: odometry(slow[i], log.true_state[rows[i]])),
        '/wheel_voltage': (step, lambda i: t['std_msgs/msg/Float64MultiArray'](
            layout=layout, data=np.array(log.voltage_v[i], np.float64))),
        '/reference/pose': (slow, lambda i: t['geometry_msgs/msg/PoseStamped'](
            header=header(slow[i], contract.ODOM_FRAME), pose=_pose(*log.ref_pose[rows[i]]))),
        '/plant/true_inertia': (tm.inertia_ns, lambda i: inertia_stamped(
            tm.inertia_ns[i], truth[i].mass_kg, truth[i].com_x_m, truth[i].inertia_kg_m2)),
        '/estimator/inertia': (ens, lambda i: inertia_stamped(ens[i], est.mass_kg[i], -est.d_m[i], est.inertia_kg_m2[i])),
        '/estimator/payload_mass': (ens, lambda i: t['std_msgs/msg/Float64'](data=float(est.payload_kg[i]))),
        '/estimator/prediction_error': (ens, lambda i: twist_stamped(ens[i], est.e_v[i], est.e_w[i])),
        '/diagnostics': (tm.diag_ns, lambda i: diagnostic_message(est, int(tm.diag_rows[i]), int(tm.diag_ns[i]),
                                                                         feedforward)),
        '/tf': (tf_ns, lambda i: tf_message(int(tf_ns[i]), *log.odom[rows[i], :3], *log.joint_pos_rad[rows[i]],
                                            robot.wheel_separation_m, robot.wheel_radius_m)),
        '/robot_description': (description_ns, lambda i: t['std_msgs/msg/String'](data=robot_urdf(robot, payload))),
        '/tf_static': (description_ns, lambda i: tf_static(int(description_ns[i]), robot_urdf(robot, payload))),
    }


def encode(log: SimLog, tm: Times | None = None) -> dict[str, tuple[np.ndarray, list[bytes]]]:
    """Every contract topic of `log`, each message built and serialized by the typestore."""
    tm = tm or times(log)
    ts = contract.typestore()
    out = {}
    for topic, (t_ns, build) in builders(log, tm).items():
        msgtype = contract.KNOWN[topic].msgtype
        out[topic] = (t_ns, [bytes(ts.serialize_cdr(build(i), msgtype)) for i in range(len(t_ns))])
    return out
