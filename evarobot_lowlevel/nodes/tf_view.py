"""The recorder's /tf: one TFMessage per recorded /odom, as the offline bags have it (interfaces/view.py).

tf2_msgs is not among the PyPI ROS packages, so no node publishes /tf; the recorder writes it from what it
records: the odometry's pose (odom -> base_link), the wheels' joint positions of the latest joint_states,
and the wheel placement of the latest robot_description (the plant's; the model's defaults before one came).
Each robot_description also gives a /tf_static of its fixed joints (caster and payload links).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from rclpy.serialization import deserialize_message

from evarobot_lowlevel.interfaces import contract, layouts, view
from evarobot_lowlevel.model.params import RobotParams

TF_MSGTYPE = contract.KNOWN[view.TF_TOPIC].msgtype


class OdomTf:
    """Turns raw /odom into raw /tf, with the latest wheel positions and robot description."""

    def __init__(self, prefix: str = '') -> None:
        """The model's default wheel placement, wheels at 0 rad; frames with `prefix` (contract.frame_prefix)."""
        self.prefix = prefix
        robot = RobotParams()
        self.wheel_separation_m = robot.wheel_separation_m
        self.wheel_radius_m = robot.wheel_radius_m
        self.wheel_rad = np.zeros((1, 2))
        self.odom_layout = layouts.odometry(prefix + contract.ODOM_FRAME, prefix + contract.BASE_FRAME)
        self.js_layout = layouts.joint_state('', contract.JOINT_NAMES, 2, 2, 2)
        self.skipped = 0  # odometry in other frames or not decodable
        self._js_raw: bytes | None = None  # the latest joint_states, not decoded yet

    def joint_states(self, raw: bytes) -> None:
        """Keep the latest joint_states (1 kHz): decoded only when an /odom needs its wheel positions."""
        self._js_raw = raw

    def _wheels(self) -> None:
        """The wheel positions of the kept joint_states (the plant's fixed layout, else any)."""
        raw, self._js_raw = self._js_raw, None
        if raw is None:
            return
        raw2 = np.frombuffer(raw, np.uint8)[None, :]
        if len(raw) >= self.js_layout.size and self.js_layout.matches(raw2)[0]:
            self.wheel_rad = np.array(self.js_layout.decode(raw2)['position'], np.float64).reshape(1, 2)
            return
        from sensor_msgs.msg import JointState

        try:
            msg = deserialize_message(raw, JointState)
        except Exception:  # noqa: BLE001 - a damaged message: the last positions stay
            return
        names = list(msg.name)
        if all(n in names for n in contract.JOINT_NAMES) and len(msg.position) == len(names):
            self.wheel_rad = np.array([[msg.position[names.index(n)] for n in contract.JOINT_NAMES]], np.float64)

    def robot_description(self, raw: bytes, t_ns: int = 0) -> bytes | None:
        """Take the wheel joints' placement from a robot_description (std_msgs/String, URDF); its fixed joints as
        a raw /tf_static TFMessage stamped `t_ns`, None when it is no URDF."""
        from std_msgs.msg import String

        try:
            urdf = deserialize_message(raw, String).data
            root = ET.fromstring(urdf)
        except Exception:  # noqa: BLE001 - not a URDF: the placement stays
            return None
        self._wheel_placement(root)
        fixed = view.fixed_joints(urdf)
        return None if fixed is None else view.tf_static_message(fixed, t_ns, self.prefix)

    def _wheel_placement(self, root: ET.Element) -> None:
        y_z = {}
        for joint in root.iter('joint'):
            origin = joint.find('origin')
            if joint.get('name') in contract.JOINT_NAMES and origin is not None:
                try:
                    _, y_m, z_m = (float(v) for v in origin.get('xyz', '0 0 0').split())
                except ValueError:
                    return
                y_z[joint.get('name')] = (y_m, z_m)
        if len(y_z) == 2:
            (y_left, z_left), (y_right, _) = (y_z[n] for n in contract.JOINT_NAMES)
            if y_left - y_right > 0 and z_left > 0:
                self.wheel_separation_m, self.wheel_radius_m = y_left - y_right, z_left

    def odom(self, raw: bytes) -> tuple[int, bytes] | None:
        """(stamp ns, raw TFMessage) of an /odom message in (prefixed) odom -> base_link, else None (counted)."""
        raw2 = np.frombuffer(raw, np.uint8)[None, :]
        if not (len(raw) >= self.odom_layout.size and self.odom_layout.matches(raw2)[0]):
            self.skipped += 1
            return None
        rec = self.odom_layout.decode(raw2)
        t_ns = int(rec['header.stamp.sec'][0]) * 1_000_000_000 + int(rec['header.stamp.nanosec'][0])
        pose = np.array([[rec[f'pose.pose.{name}'][0] for name in ('position.x', 'position.y', 'orientation.z',
                                                                    'orientation.w')]], np.float64)
        if not np.all(np.isfinite(pose)):
            self.skipped += 1
            return None
        self._wheels()
        msg = view.tf_messages(np.array([t_ns], np.int64), pose, self.wheel_rad, self.wheel_separation_m,
                               self.wheel_radius_m, self.prefix)
        return t_ns, msg.tobytes()
