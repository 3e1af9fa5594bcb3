"""The bag contract: every topic this package records, with its type, QoS and nominal rate."""

from __future__ import annotations

import dataclasses
import functools

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

BAG_VERSION = 9
ROS_DISTRO = 'kilted'  # the distro whose message definitions every bag is written with (typestore below)
# rclpy's major version per distro (the PyPI wheels carry no ROS_DISTRO): the bag's ros_distro without it.
RCLPY_DISTROS = {3: 'humble', 7: 'jazzy', 9: 'kilted'}
STORAGES = ('mcap', 'sqlite3')
JOINT_NAMES = ('left_wheel_joint', 'right_wheel_joint')
BASE_FRAME = 'base_link'
ODOM_FRAME = 'odom'
# /diagnostics status names: the publishing node's full name (its namespace and node name), hardware_id the
# robot's namespace (`evarobot` for the root namespace), so that robots on one domain never share a status.
HARDWARE_ID = 'evarobot'  # hardware_id of the robot in the root namespace (offline bags)
ESTIMATOR_NODE, CONTROLLER_NODE, PLANT_NODE, TRAJECTORY_NODE = 'estimator', 'controller', 'plant', 'trajectory'
LEGACY_STATUS_PREFIX = 'evarobot_lowlevel/'  # bags of versions before per-robot names: evarobot_lowlevel/<node>


def status_name(namespace: str, node: str) -> str:
    """The status name of node `node` in `namespace`: its full name, e.g. /robot1/estimator."""
    return '/' + '/'.join(part for part in (namespace.strip('/'), node) if part)


def hardware_id(namespace: str) -> str:
    """hardware_id of the robot in `namespace`: the namespace without slashes, `evarobot` for the root."""
    return namespace.strip('/') or HARDWARE_ID


def frame_prefix(namespace: str) -> str:
    """The prefix of the frames of the robot in `namespace` (diff_drive_controller's tf_frame_prefix):
    `robot1/` for /robot1, empty for the root namespace."""
    stripped = namespace.strip('/')
    return f'{stripped}/' if stripped else ''


def status_node(name: str) -> str:
    """The node name a status name ends with (`estimator` of /robot1/estimator and of legacy names)."""
    return name.rsplit('/', 1)[-1]


def is_status_of(name: str, node: str, namespace: str | None = None) -> bool:
    """Status `name` is node `node`'s (in `namespace`, if given; legacy names count as the root's)."""
    if name == LEGACY_STATUS_PREFIX + node:
        return namespace is None or not namespace.strip('/')
    if namespace is not None:
        return name == status_name(namespace, node)
    return name.startswith('/') and status_node(name) == node


DIAGNOSTIC_NAME = status_name('', ESTIMATOR_NODE)  # the estimator's status in the root namespace (offline bags)
CONTROLLER_DIAGNOSTIC_NAME = status_name('', CONTROLLER_NODE)  # sim bags: the feedforward mode
SUPPLY_V = 12.0  # default supply voltage (docs/model.md)
ROBOT_MASS_KG = 13.402  # default robot mass without payload, when a bag does not say
# A standard deviation above these makes the diagnostic WARN.
# A command stamp further than this from the graph's time is on another clock: timed by its arrival.
STAMP_TOLERANCE_S = 5.0
HUGE_STD = {'mass_std_kg': 5.0, 'd_std_m': 0.5, 'inertia_std_kg_m2': 5.0}
WANTS_KEY = 'wants_excitation'  # the estimator's /diagnostics key: '1' or '0' (estimation/wish.py)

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
# Topics only a live graph has (the recorder records them; `evarobot sim` writes none): a teleop's Twist
# commands, timed in the bag by their arrival (headerless), as the controller and the estimator time them.
LIVE_TOPICS: tuple[Topic, ...] = (
    Topic('/cmd_vel_unstamped', 'geometry_msgs/msg/Twist', qos(), None),
)
# Topics for viewers (interfaces/view.py): written into every bag from /odom, joint positions and the robot model.
VIEW_TOPICS: tuple[Topic, ...] = (
    Topic('/tf', 'tf2_msgs/msg/TFMessage', qos(100), 50.0),
    Topic('/robot_description', 'std_msgs/msg/String', qos(1, transient_local=True), None),
    Topic('/tf_static', 'tf2_msgs/msg/TFMessage', qos(1, transient_local=True), None),
)
SIM_BAG: dict[str, Topic] = {t.name: t for t in (*TOPICS, *VIEW_TOPICS)}  # every topic `evarobot sim` writes
# every topic with a known type
KNOWN: dict[str, Topic] = {**BY_NAME, **{t.name: t for t in LIVE_TOPICS}, **{t.name: t for t in VIEW_TOPICS}}


def ros_distro() -> str:
    """The ROS 2 distro bags name in metadata.yaml: $ROS_DISTRO, else the installed rclpy's, else kilted.

    rclpy's version is read from the package metadata, so this module still imports nothing of ROS.
    """
    import importlib.metadata
    import os

    named = os.environ.get('ROS_DISTRO', '').strip()
    if named:
        return named
    try:
        major = int(importlib.metadata.version('rclpy').split('.')[0])
    except (importlib.metadata.PackageNotFoundError, ValueError):
        return ROS_DISTRO
    return RCLPY_DISTROS.get(major, ROS_DISTRO)


@functools.cache
def typestore() -> Typestore:
    """The ROS 2 Kilted typestore every bag of this package uses."""
    return get_typestore(Stores.ROS2_KILTED)
