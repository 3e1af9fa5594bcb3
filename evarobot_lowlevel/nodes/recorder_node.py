"""recorder_node: every topic of the contract in its namespace (plus /clock, /diagnostics) into a rosbag2 bag.

Raw subscriptions (no deserialisation) written with the bag layer's crash-safe `ChunkedBagWriter` (bag
version 9, mcap by default, sqlite3 on request): one storage file, as `ros2 bag record` writes, whose
checksummed chunks are closed every `chunk_s` (0.25 s) of plant time and of wall time, so a SIGKILLed
recorder loses at most that (`evarobot recover` reindexes the file). A new file is started only with
`max_bag_duration_s` or `max_bag_size_bytes`. Each topic carries the QoS its publishers offer; /clock
is read best effort (rosbag2's ClockQoS, as the plant and `evarobot play` publish it, or reliable). Bag time
of a message is its header stamp (plant time), /clock's clock, or, for headerless messages (a teleop's
cmd_vel_unstamped) and stamps on another clock (a teleop's wall time in a sim-time graph: further than
contract.STAMP_TOLERANCE_S from the newest stamp and from the recorder's clock), its arrival: the newest
stamp seen so far. So the bag times a teleop's commands as the controller and the estimator do. SIGINT/SIGTERM close the bag complete; messages still queued in DDS at that moment
are not recorded.

The callbacks only queue the raw bytes; one writer thread owns the bag (serializing the storage files,
closing and fsyncing a split every second), so a slow disk never stalls the executor, and with it a
lockstep graph sharing the process. The thread mostly waits on I/O, which releases the GIL.
"""

from __future__ import annotations

import collections
import importlib
import json
import os
import threading
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from evarobot_lowlevel.interfaces import contract, view
from evarobot_lowlevel.bag.chunked import ChunkedBagWriter
from evarobot_lowlevel.errors import BagError, ParameterError
from evarobot_lowlevel.nodes import messages, process, ros_parameters
from evarobot_lowlevel.nodes.qos import SLOW_QOS
from evarobot_lowlevel.nodes.input_loss import LostInput, PausedWhileCrowded, StampGaps
from evarobot_lowlevel.nodes.parameter_table import RECORDER
from evarobot_lowlevel.nodes.tf_view import TF_MSGTYPE, OdomTf

# Relative names are resolved in the recorder's namespace; absolute ones are global.
TOPICS: dict[str, str] = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    'cmd_vel': 'geometry_msgs/msg/TwistStamped',
    'cmd_vel_unstamped': 'geometry_msgs/msg/Twist',  # a teleop's commands (the controller follows both)
    'joint_states': 'sensor_msgs/msg/JointState',
    messages.DRIVER_TOPIC: 'sensor_msgs/msg/JointState',  # the PI's input when joint_states are slower
    'wheel_voltage_cmd': 'std_msgs/msg/Float64MultiArray',
    'wheel_voltage': 'std_msgs/msg/Float64MultiArray',
    'wheel_speed_reference': 'sensor_msgs/msg/JointState',
    'odom': 'nav_msgs/msg/Odometry',
    'ground_truth': 'nav_msgs/msg/Odometry',
    'reference/pose': 'geometry_msgs/msg/PoseStamped',
    'reference/path': 'nav_msgs/msg/Path',
    'plant/true_inertia': 'geometry_msgs/msg/InertiaStamped',
    'estimator/inertia': 'geometry_msgs/msg/InertiaStamped',
    'estimator/payload_mass': 'std_msgs/msg/Float64',
    'estimator/prediction_error': 'geometry_msgs/msg/TwistStamped',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',  # also the adaptive controller's input
    '/parameter_events': 'rcl_interfaces/msg/ParameterEvent',  # parameters changed while running
    'robot_description': 'std_msgs/msg/String',  # the plant's URDF (transient local)
}
LATCHED = ('reference/path', 'plant/true_inertia', 'robot_description')
# /tf is written from these (nodes/tf_view.py): tf2_msgs is not among the PyPI ROS packages.
TF_SOURCES = ('odom', 'joint_states', 'robot_description')
# Subscribed best effort, so that best-effort publishers (rosbag2's ClockQoS: the plant, `evarobot play`,
# `ros2 bag play`) and reliable ones alike are recorded; a reliable reader would refuse the former.
BEST_EFFORT = ('/clock',)
GAP_TOPICS = ('/clock', 'joint_states')  # regular streams whose losses are counted by their stamps
# Types whose first field is a std_msgs/Header or builtin_interfaces/Time.
STAMPED = {'rosgraph_msgs/msg/Clock', 'geometry_msgs/msg/TwistStamped', 'sensor_msgs/msg/JointState',
           'nav_msgs/msg/Odometry', 'geometry_msgs/msg/PoseStamped', 'nav_msgs/msg/Path',
           'geometry_msgs/msg/InertiaStamped', 'diagnostic_msgs/msg/DiagnosticArray'}
# (rcl_interfaces/ParameterEvent has a stamp, but on each node's own clock: timed by its arrival.)
_INFINITE_NS = 9223372036854775807


def message_class(msgtype: str):
    """rclpy message class of 'pkg/msg/Name'."""
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def _duration(ns: int) -> QosTime:
    if ns <= 0 or ns >= _INFINITE_NS or ns >= 2**31 * 1_000_000_000:
        return QosTime(9223372036, 854775807)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def to_bag_qos(q: QoSProfile) -> Qos:
    """rclpy QoSProfile → rosbags Qos (the enum values are rmw's in both)."""
    return Qos(
        history=QosHistory(int(q.history)), depth=int(q.depth), reliability=QosReliability(int(q.reliability)),
        durability=QosDurability(int(q.durability)), deadline=_duration(q.deadline.nanoseconds),
        lifespan=_duration(q.lifespan.nanoseconds), liveliness=QosLiveliness(int(q.liveliness)),
        liveliness_lease_duration=_duration(q.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )


def header_stamp_ns(raw: bytes) -> int:
    """Stamp of a CDR message whose first field is a Time (little-endian CDR)."""
    if len(raw) < 12:
        return -1
    little = raw[1] & 1
    order = 'little' if little else 'big'
    sec = int.from_bytes(raw[4:8], order, signed=True)
    nsec = int.from_bytes(raw[8:12], order)
    return sec * 1_000_000_000 + nsec


def _custom_data(text: str) -> dict[str, str]:
    """The `custom_data` parameter: '' or a JSON object of strings; anything else is a ParameterError."""
    if not text:
        return {}
    try:
        value = json.loads(text)
    except ValueError:
        value = None
    if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
        raise ParameterError(f'custom_data = {text[:60]!r} is invalid: must be a JSON object of strings')
    return value


class RecorderNode(Node):
    """Raw-subscription rosbag2 recorder of the Evarobot contract topics."""

    def __init__(self, **kwargs) -> None:
        """Open the bag and subscribe every contract topic."""
        super().__init__('recorder', **kwargs)
        ros_parameters.lock_use_sim_time(self)
        self.bag_path = ros_parameters.declare(self, RECORDER['bag_path'])
        self.storage = ros_parameters.declare(self, RECORDER['storage'])
        depth = ros_parameters.declare(self, RECORDER['queue_depth'])
        chunk_s = ros_parameters.declare(self, RECORDER['chunk_s'])
        max_duration_s = ros_parameters.declare(self, RECORDER['max_bag_duration_s'])
        max_size = ros_parameters.declare(self, RECORDER['max_bag_size_bytes'])
        threaded = ros_parameters.declare(self, RECORDER['writer_thread'])
        custom_json = ros_parameters.declare(self, RECORDER['custom_data'])
        custom_data = _custom_data(custom_json)
        path = Path(self.bag_path or f'evarobot_{os.getpid()}')
        if path.exists():
            raise BagError(f'{path}: exists already, not overwriting')
        if not path.parent.is_dir():
            raise BagError(f'{path}: parent folder {path.parent} does not exist')
        self.path = path
        self.ts = contract.typestore()
        self.writer: ChunkedBagWriter | None = ChunkedBagWriter(
            path, self.storage, (), chunk_s=chunk_s, max_duration_s=max_duration_s, max_size_bytes=max_size,
            typestore=self.ts, custom_data=custom_data)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.lost = LostInput(self)  # messages lost before they reached the recorder, by stamps (GAP_TOPICS)
        self.latest_ns = 0
        self.closed = False
        self.tf = OdomTf(contract.frame_prefix(self.get_namespace()))
        self.tf_topic = self.resolve_topic_name(view.TF_TOPIC)
        self.tf_static_topic = self.resolve_topic_name(view.STATIC_TOPIC)
        self.gaps: dict[str, StampGaps] = {}  # by topic: the losses counted by stamps
        for name, msgtype in TOPICS.items():
            resolved = self.resolve_topic_name(name)
            latched = name in LATCHED
            keep_all = depth == 0 and not latched
            qos = QoSProfile(history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
                             depth=1 if latched or keep_all else depth,
                             reliability=(ReliabilityPolicy.BEST_EFFORT if name in BEST_EFFORT
                                          else ReliabilityPolicy.RELIABLE),
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            self.counts[resolved] = 0
            self.lost.events(resolved)  # no message_lost event callbacks (nodes/input_loss.py)
            if name in GAP_TOPICS:
                self.gaps[resolved] = StampGaps()
            callback = self._callback(resolved, msgtype, self.gaps.get(resolved), name if name in TF_SOURCES else None)
            self.create_subscription(message_class(msgtype), name, callback, qos, raw=True)
        self.crowd = PausedWhileCrowded(self, self.gaps)  # a second publisher's stamps could read as gaps
        self.queue: collections.deque[tuple] = collections.deque()
        self.stopping = threading.Event()
        self.error: BaseException | None = None
        self.thread: threading.Thread | None = None
        if threaded:
            self.thread = threading.Thread(target=self._write_loop, name='recorder_writer', daemon=True)
            self.thread.start()
        else:
            self.poll_timer = self.create_timer(0.05, self._write_queued,
                                                clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', SLOW_QOS)
        self.diag_timer = self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'recording {len(TOPICS)} topics into {path} ({self.storage})')

    @property
    def lost_total(self) -> int:
        """Messages reported lost on every topic."""
        return self.lost.total

    def publish_diagnostics(self) -> None:
        """Recorded and lost messages on /diagnostics (ERROR once any is lost); where each loss was."""
        for topic, gaps in self.gaps.items():
            for how, first_ns, n in gaps.take_holes():
                self.get_logger().error(f'{topic}: {n} missing from stamp {first_ns * 1e-9:.3f} s ({how}; '
                                        f'{len(self.queue)} queued)')
        status = DiagnosticStatus(name=self.get_fully_qualified_name(),
                                  hardware_id=contract.hardware_id(self.get_namespace()))
        lost = {t: n for t, n in self.lost.counts.items() if n}
        paused = ', '.join(f'{t} ({n} publishers)' for t, n in self.crowd.paused().items())
        status.level = (DiagnosticStatus.ERROR if lost else DiagnosticStatus.WARN if paused
                        else DiagnosticStatus.OK)
        status.message = (f'{self.lost_total} messages lost: ' + ', '.join(f'{t} {n}' for t, n in lost.items())
                          if lost else f'{sum(self.counts.values())} messages recorded, none lost'
                          + (f'; loss count paused on {paused}' if paused else ''))
        status.values = [KeyValue(key='recorded', value=str(sum(self.counts.values()))),
                         KeyValue(key='lost', value=str(self.lost_total)),
                         KeyValue(key='queued', value=str(len(self.queue))),
                         KeyValue(key='loss_count_paused_on', value=paused)]
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [status]
        self.pub_diag.publish(msg)

    def _write_queued(self) -> None:
        """Inline writing (writer_thread: false): called after each message and by a timer."""
        if self.writer is None:
            return
        _drain(self.writer, self.queue)
        self.writer.poll()

    def _write_loop(self) -> None:
        """Writer thread: drain the queue into the bag; close due splits also when messages stop."""
        writer, queue = self.writer, self.queue
        try:
            while True:
                stop = self.stopping.is_set()  # read before draining: nothing queued before it is left out
                _drain(writer, queue)
                if stop:
                    break
                writer.poll()
                self.stopping.wait(0.002)
        except BaseException as err:  # noqa: BLE001 - reported by close()
            self.error = err
        finally:
            writer.close()

    def _on_graph_clock(self, t_ns: int) -> bool:
        """A stamp near the newest one (or the first), or near the recorder's clock: the graph's time."""
        tolerance_ns = contract.STAMP_TOLERANCE_S * 1e9
        if not self.latest_ns or abs(t_ns - self.latest_ns) <= tolerance_ns:
            return True
        return abs(t_ns - self.get_clock().now().nanoseconds) <= tolerance_ns

    def _callback(self, topic: str, msgtype: str, gaps: StampGaps | None = None, tf_source: str | None = None):
        stamped = msgtype in STAMPED
        counts = self.counts
        lost = self.lost

        def on_message(raw: bytes) -> None:
            if self.writer is None:
                return
            if topic not in self.connections:
                self._connect(topic, msgtype)
            if stamped:
                t_ns = header_stamp_ns(raw)
                if gaps is not None and t_ns > 0:
                    missing = gaps.missing(t_ns)
                    if missing:
                        lost.add(topic, missing)
                if t_ns <= 0 or not self._on_graph_clock(t_ns):
                    t_ns = self.latest_ns  # no stamp, or another clock's: timed by its arrival
                elif t_ns > self.latest_ns:
                    self.latest_ns = t_ns
            else:
                t_ns = self.latest_ns
            self.queue.append((topic, t_ns, raw))
            counts[topic] += 1
            if tf_source is not None:
                self._feed_tf(tf_source, raw, t_ns)
            if self.thread is None:
                self._write_queued()

        return on_message

    def _feed_tf(self, source: str, raw: bytes, t_ns: int) -> None:
        """An /odom gives a /tf at its bag time, a robot_description a /tf_static; joint_states and
        robot_description update what /tf uses."""
        if source == 'odom':
            out = self.tf.odom(raw)
            topic, key, msg = self.tf_topic, view.TF_TOPIC, None if out is None else out[1]
        elif source == 'robot_description':
            topic, key, msg = self.tf_static_topic, view.STATIC_TOPIC, self.tf.robot_description(raw, t_ns)
        else:
            self.tf.joint_states(raw)
            return
        if msg is None:
            return
        if topic not in self.connections:
            qos = [contract.KNOWN[key].qos]
            self.queue.append((None, topic, TF_MSGTYPE, qos))
            self.connections[topic] = qos
            self.counts[topic] = 0
        self.queue.append((topic, t_ns, msg))
        self.counts[topic] += 1

    def _connect(self, topic: str, msgtype: str):
        infos = self.get_publishers_info_by_topic(topic)
        offered = [to_bag_qos(info.qos_profile) for info in infos]
        known = contract.KNOWN.get(topic)
        if known is not None:
            # Discovery does not carry a remote publisher's history (depth 0): the contract's, as the
            # offline bags write it (/clock keep last 1, as rosbag2's ClockQoS).
            offered = [q._replace(history=known.qos.history, depth=known.qos.depth) if q.depth == 0
                       else q for q in offered] or [known.qos]
        self.queue.append((None, topic, msgtype, offered))
        self.connections[topic] = offered

    def close(self) -> None:
        """Close the bag (complete and readable); idempotent."""
        if self.writer is None:
            return
        if self.thread is None:
            self._write_queued()
            self.poll_timer.cancel()
            writer, self.writer = self.writer, None
            writer.close()
        else:
            self.writer = None
            self.stopping.set()
            self.thread.join()  # writes what is queued, closes the last split, writes the final metadata
        self.closed = True
        if self.error is not None:
            raise BagError(f'{self.path}: writing failed: {self.error}') from self.error
        for topic, gaps in self.gaps.items():
            self.lost.add(topic, gaps.flush())  # holes the stream had not yet gone past
        total = sum(self.counts.values())
        lost = f', {self.lost_total} LOST before recording' if self.lost_total else ', none lost'
        self.get_logger().info(f'bag {self.path} closed: {total} messages{lost}')


def _drain(writer: ChunkedBagWriter, queue: collections.deque) -> None:
    """Write every queued item: (None, topic, type, qos) adds a topic, (topic, t_ns, raw) a message."""
    while queue:
        item = queue.popleft()
        if item[0] is None:
            writer.add_topic(*item[1:])
        else:
            writer.write(*item)


def main(args: list[str] | None = None) -> None:
    """Console script `recorder_node`."""
    process.run_node(RecorderNode, args, build_owns_data=True)  # the bag is opened while building


if __name__ == '__main__':
    main()
