"""What viewers need in a bag: /tf (odom -> base_link and the wheel joints), /tf_static and /robot_description.

Written with the package's own CDR layouts and the Kilted typestore's tf2_msgs/msg/TFMessage definition, so
no tf2_msgs is needed at run time. One TFMessage per /odom sample, stamped as it, with three transforms:
odom -> base_link (the odometry's pose) and base_link -> each wheel link (the wheel's joint position at
that stamp, about the link's y axis; description/urdf.py places the links). /tf_static holds the URDF's
fixed joints (the caster and the payload links), one TFMessage with each /robot_description, as
robot_state_publisher publishes them.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
from numpy.typing import NDArray

from evarobot_lowlevel.interfaces import contract, layouts
from evarobot_lowlevel.interfaces.cdr import Bytes2D, Layout, stamp_fields
from evarobot_lowlevel.description.urdf import LEFT_WHEEL_LINK, RIGHT_WHEEL_LINK

TF_TOPIC = '/tf'
STATIC_TOPIC = '/tf_static'
DESCRIPTION_TOPIC = '/robot_description'
# (parent, child) of each transform, in message order
TRANSFORMS = ((contract.ODOM_FRAME, contract.BASE_FRAME), (contract.BASE_FRAME, LEFT_WHEEL_LINK),
              (contract.BASE_FRAME, RIGHT_WHEEL_LINK))


def transforms(prefix: str = '') -> tuple[tuple[str, str], ...]:
    """TRANSFORMS with every frame prefixed (contract.frame_prefix of the robot's namespace)."""
    return tuple((prefix + parent, prefix + child) for parent, child in TRANSFORMS)


def tf_layout(prefix: str = '') -> Layout:
    """tf2_msgs/msg/TFMessage with the three TRANSFORMS (frames prefixed); fields `t<i>.<TransformStamped field>`."""
    return layouts.tf_message(transforms(prefix))


def tf_messages(t_ns: NDArray[np.int64], pose: NDArray[np.float64], wheel_rad: NDArray[np.float64],
                wheel_separation_m: float, wheel_radius_m: float, prefix: str = '') -> Bytes2D:
    """One TFMessage per stamp: `pose` (N, 4) x m, y m and the quaternion's z, w of base_link in odom (the
    odometry's own numbers); `wheel_rad` (N, 2) the left and right joint positions; frames prefixed."""
    n = len(t_ns)
    half = 0.5 * wheel_separation_m
    values: dict[str, object] = {}
    for i in range(len(TRANSFORMS)):
        values.update(stamp_fields(f't{i}.header.stamp', np.asarray(t_ns, np.int64)))
    values.update({'t0.transform.translation.x': pose[:, 0], 't0.transform.translation.y': pose[:, 1],
                   't0.transform.translation.z': 0.0, 't0.transform.rotation.x': 0.0,
                   't0.transform.rotation.y': 0.0, 't0.transform.rotation.z': pose[:, 2],
                   't0.transform.rotation.w': pose[:, 3]})
    for i, (y_m, column) in enumerate(((half, 0), (-half, 1)), start=1):
        angle = wheel_rad[:, column]
        values.update({f't{i}.transform.translation.x': 0.0, f't{i}.transform.translation.y': y_m,
                       f't{i}.transform.translation.z': wheel_radius_m, f't{i}.transform.rotation.x': 0.0,
                       f't{i}.transform.rotation.y': np.sin(0.5 * angle), f't{i}.transform.rotation.z': 0.0,
                       f't{i}.transform.rotation.w': np.cos(0.5 * angle)})
    return tf_layout(prefix).encode(n, values)


def description_message(urdf: str) -> bytes:
    """std_msgs/msg/String holding `urdf`."""
    return Layout('std_msgs/msg/String').string(urdf).template()


FixedJoint = tuple[str, str, tuple[float, float, float], tuple[float, float, float, float]]


def fixed_joints(urdf: str) -> list[FixedJoint] | None:
    """(parent, child, xyz in m, quaternion x, y, z, w) of every fixed joint of `urdf`; None when it is no URDF."""
    try:
        root = ET.fromstring(urdf)
        joints = []
        for joint in root.iter('joint'):
            parent, child, origin = joint.find('parent'), joint.find('child'), joint.find('origin')
            if joint.get('type') != 'fixed' or parent is None or child is None:
                continue
            xyz = tuple(float(v) for v in (origin.get('xyz', '0 0 0') if origin is not None else '0 0 0').split())
            rpy = tuple(float(v) for v in (origin.get('rpy', '0 0 0') if origin is not None else '0 0 0').split())
            if len(xyz) != 3 or len(rpy) != 3 or not all(map(math.isfinite, xyz + rpy)):
                return None
            joints.append((parent.get('link', ''), child.get('link', ''), xyz, _quaternion(*rpy)))
    except (ET.ParseError, ValueError):
        return None
    return joints


def _quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """x, y, z, w of URDF's fixed-axis roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def tf_static_message(joints: list[FixedJoint], t_ns: int, prefix: str = '') -> bytes:
    """One TFMessage of the fixed `joints` (fixed_joints), stamped `t_ns`, frames prefixed."""
    pairs = tuple((prefix + parent, prefix + child) for parent, child, _, _ in joints)
    values: dict[str, object] = {}
    for i, (_, _, xyz, quat) in enumerate(joints):
        values.update(stamp_fields(f't{i}.header.stamp', np.array([t_ns], np.int64)))
        for axis, v in zip('xyz', xyz):
            values[f't{i}.transform.translation.{axis}'] = v
        for axis, v in zip('xyzw', quat):
            values[f't{i}.transform.rotation.{axis}'] = v
    return layouts.tf_message(pairs).encode(1, values).tobytes()
