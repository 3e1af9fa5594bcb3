"""Live /tf from the plant's odometry, where tf2_msgs is importable (it is not among the PyPI ROS packages).

Each /odom sample gives one TFMessage (odom -> base_link and the two wheel links), the bytes the
recorder writes into the bag (interfaces/view.py, the project's own CDR encoder), published serialized
on the real tf2_msgs/msg/TFMessage type. Without tf2_msgs nothing is published and the node says so
once at debug level; the bag's /tf is the recorder's either way.
"""

from __future__ import annotations

import math

import numpy as np

from evarobot_lowlevel.interfaces import view
from evarobot_lowlevel.nodes.qos import SLOW_QOS


class LiveTf:
    """Publishes /tf for each odometry sample, or nothing where tf2_msgs is missing (`active` False)."""

    def __init__(self, node, prefix: str, wheel_separation_m: float, wheel_radius_m: float) -> None:
        """A /tf publisher on `node` (frames with `prefix`), if tf2_msgs imports; else one debug line."""
        self.prefix = prefix
        self.wheel_separation_m = wheel_separation_m
        self.wheel_radius_m = wheel_radius_m
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            self.pub = None
            node.get_logger().debug('tf2_msgs is not importable: no live /tf (bags get /tf from the recorder)')
            return
        self.pub = node.create_publisher(TFMessage, view.TF_TOPIC, SLOW_QOS)

    @property
    def active(self) -> bool:
        """/tf is published."""
        return self.pub is not None

    def publish(self, stamp_ns: int, x_m: float, y_m: float, yaw_rad: float, wheel_l_rad: float,
                wheel_r_rad: float) -> None:
        """One TFMessage: base_link at (x, y, yaw) in odom, the wheels at their joint positions."""
        if self.pub is None:
            return
        pose = np.array([[x_m, y_m, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad)]], np.float64)
        wheels = np.array([[wheel_l_rad, wheel_r_rad]], np.float64)
        raw = view.tf_messages(np.array([stamp_ns], np.int64), pose, wheels, self.wheel_separation_m,
                               self.wheel_radius_m, self.prefix)
        self.pub.publish(raw.tobytes())
