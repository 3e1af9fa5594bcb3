"""The bag contract: every topic this package records, with its type, QoS and nominal rate."""

from __future__ import annotations

import dataclasses
import functools

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

BAG_VERSION = 9
STORAGES = ('mcap', 'sqlite3')
JOINT_NAMES = ('left_wheel_joint', 'right_wheel_joint')
BASE_FRAME = 'base_link'
ODOM_FRAME = 'odom'
DIAGNOSTIC_NAME = 'evarobot_lowlevel/estimator'
CONTROLLER_DIAGNOSTIC_NAME = 'evarobot_lowlevel/controller'  # controller_node's status; sim bags: the feedforward mode
HARDWARE_ID = 'evarobot'
SUPPLY_V = 12.0  # default supply voltage (docs/model.md)
ROBOT_MASS_KG = 13.402  # default robot mass without payload, when a bag does not say
# A standard deviation above these makes the diagnostic WARN.
HUGE_STD = {'mass_std_kg': 5.0, 'd_std_m': 0.5, 'inertia_std_kg_m2': 5.0}

_INFINITE = QosTime(9223372036, 854775807)  # rosbag2 spelling of RMW_DURATION_INFINITE


def qos(depth: int = 10, *, reliable: bool = True, transient_local: bool = False) -> Qos:
    """A keep-last QoS profile as offered_qos_profiles metadata."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


@dataclasses.dataclass(frozen=True)
class Topic:
    """One contract topic; `rate_hz` None means on change, 0 means every control step."""

    name: str
    msgtype: str
    qos: Qos
    rate_hz: float | None


STEP = 0.0  # rate_hz value meaning "every control step"

TOPICS: tuple[Topic, ...] = (
    Topic('/clock', 'rosgraph_msgs/msg/Clock', qos(1, reliable=False), STEP),
    Topic('/cmd_vel', 'geometry_msgs/msg/TwistStamped', qos(), STEP),
    Topic('/joint_states', 'sensor_msgs/msg/JointState', qos(), STEP),
    Topic('/odom', 'nav_msgs/msg/Odometry', qos(), 50.0),
    Topic('/ground_truth', 'nav_msgs/msg/Odometry', qos(), 50.0),
    Topic('/wheel_voltage', 'std_msgs/msg/Float64MultiArray', qos(), STEP),
    Topic('/reference/pose', 'geometry_msgs/msg/PoseStamped', qos(), 50.0),
    Topic('/plant/true_inertia', 'geometry_msgs/msg/InertiaStamped', qos(1, transient_local=True), None),
    Topic('/estimator/inertia', 'geometry_msgs/msg/InertiaStamped', qos(), 50.0),
    Topic('/estimator/payload_mass', 'std_msgs/msg/Float64', qos(), 50.0),
    Topic('/estimator/prediction_error', 'geometry_msgs/msg/TwistStamped', qos(), 50.0),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', qos(), 1.0),
)

BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}


@functools.cache
def typestore() -> Typestore:
    """The ROS 2 Kilted typestore every bag of this package uses."""
    return get_typestore(Stores.ROS2_KILTED)
