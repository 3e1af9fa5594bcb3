"""JointStatesGuard: the controller and the estimator use joint_states only while one node publishes them.

Every `guard.watch_period_s` (0.1 s) the guard looks at the topic's publishers in the ROS graph. While
there is more than one, no sample can be told apart from a forgery, so every sample is counted and, by default
(`guard.ignore_suspect_joint_states`), ignored: the controller sends nothing and the estimator holds its
estimate. Samples whose stamp does not increase are ignored too. Both raise a diagnostics ERROR on
/diagnostics, at once and then once a second, naming the publishers (node and GID). The status is OK again
once one publisher is left and no suspect sample came for CLEAR_S (0.5 s); it is published a few times more
and then, while all is well, not at all. This stops accidents and naive forgeries on a shared DDS domain; keeping hostile nodes out is
DDS security's job (SROS2, see docs/security.md).

Why not per message: rclpy (Kilted) hands a subscription callback `(msg, MessageInfo)` with the
publisher's GID, and those GIDs match `get_publishers_info_by_topic(...).endpoint_gid`, so the plant's
samples could be kept and a forger's dropped. But the EventsExecutor (the graph's default) fails on
such a callback at the first message (`SystemError: null argument to internal routine`, raw or not);
only the SingleThreadedExecutor delivers it.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.nodes import ros_parameters
from evarobot_lowlevel.nodes.parameter_table import JOINT_STATES_GUARD
from evarobot_lowlevel.nodes.qos import SLOW_QOS

CLEAR_S = 0.5  # the ERROR clears this long after the last suspect sample (with one publisher left)
OK_REPORTS = 3  # OK statuses published after an ERROR clears


def publisher_counter(node: Node, topic: str):
    """A call that gives `node.count_publishers(topic)`, the topic resolved once: the guard asks at every
    command, and rclpy's wrapper expands and validates the name each time (about half the call's cost)."""
    fq_topic = node.resolve_topic_name(topic)
    handle = node.handle

    def count() -> int:
        with handle:
            return handle.get_count_publishers(fq_topic)
    return count


def node_fqn(info) -> str:
    """Fully qualified node name of a TopicEndpointInfo."""
    return f'{info.node_namespace.rstrip("/")}/{info.node_name}'


def describe_publisher(info) -> str:
    """'<node> (gid <hex>)' of a TopicEndpointInfo (get_publishers_info_by_topic)."""
    return f'{node_fqn(info)} (gid {bytes(info.endpoint_gid[:16]).hex()})'


class JointStatesGuard:
    """`accept()` before decoding and `accept_stamp(t_ns)` after; counts and reports what it ignored."""

    def __init__(self, node: Node, topic: str = 'joint_states') -> None:
        """Declare the guard parameters, watch the topic's publishers, start the /diagnostics report."""
        self.node = node
        self.topic = node.resolve_topic_name(topic)
        self.ignore = ros_parameters.declare(node, JOINT_STATES_GUARD['guard.ignore_suspect_joint_states'])
        self.watch_s = ros_parameters.declare(node, JOINT_STATES_GUARD['guard.watch_period_s'])
        self.last_ns: int | None = None
        self.foreign = 0  # samples taken while more than one publisher was there
        self.stale = 0
        self.crowded = False
        self.publishers: list[str] = []
        self.seen_crowded: list[str] = []
        self.pub_diag = node.create_publisher(DiagnosticArray, '/diagnostics', SLOW_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.watch_timer = node.create_timer(self.watch_s, self.watch, clock=steady)
        self.timer = node.create_timer(1.0, self.report, clock=steady)
        self._checked = False
        self.last_suspect_s = -float('inf')  # monotonic time of the last suspect sample
        self.ok_reports = OK_REPORTS  # OK statuses still to publish (after an ERROR cleared)

    def watch(self) -> None:
        """Look at the publishers of joint_states: more than one is an error."""
        infos = self.node.get_publishers_info_by_topic(self.topic)
        self.publishers = [describe_publisher(i) for i in infos]
        crowded = len(infos) > 1
        if crowded and not self.crowded:
            self.seen_crowded = list(self.publishers)
            self.node.get_logger().error(f'{self.topic}: {len(infos)} publishers ({", ".join(self.publishers)})'
                                         + (': samples ignored until one is left' if self.ignore else ''))
            self.report()
        self.crowded = crowded
        self._checked = True

    def accept(self) -> bool:
        """Whether the sample that just arrived is to be used (one publisher only)."""
        if not self._checked:
            self.watch()
        if not self.crowded:
            return True
        self.foreign += 1
        self.last_suspect_s = time.monotonic()
        return not self.ignore

    def accept_stamp(self, t_ns: int) -> bool:
        """Whether a sample stamped `t_ns` is to be used (stamps must increase)."""
        if self.last_ns is not None and t_ns <= self.last_ns:
            was_ok = self.ok
            self.stale += 1
            self.last_suspect_s = time.monotonic()
            if self.stale == 1:
                self.node.get_logger().error('joint_states: stamp does not increase'
                                             + (': sample ignored' if self.ignore else ''))
            if was_ok:  # said at once: the ERROR of a short burst clears (CLEAR_S) before the 1 s report
                self.report()
            return not self.ignore
        self.last_ns = t_ns
        return True

    @property
    def ok(self) -> bool:
        """One publisher and no suspect sample for CLEAR_S."""
        return not self.crowded and time.monotonic() - self.last_suspect_s >= CLEAR_S

    def status(self) -> DiagnosticStatus:
        """ERROR while a second publisher is there or suspect samples arrive, else OK (counts kept)."""
        status = DiagnosticStatus(name=f'{self.node.get_fully_qualified_name()}: joint_states guard',
                                  hardware_id=contract.hardware_id(self.node.get_namespace()))
        if self.ok:
            status.level = DiagnosticStatus.OK
            status.message = (f'one publisher, increasing stamps ({self.foreign} samples from a second publisher '
                              f'and {self.stale} with a stamp not increasing before)')
        else:
            status.level = DiagnosticStatus.ERROR
            parts = []
            if self.foreign or self.seen_crowded:
                parts.append(f'a second publisher ({", ".join(self.seen_crowded)}): {self.foreign} samples')
            if self.stale:
                parts.append(f'{self.stale} samples whose stamp does not increase')
            status.message = ', '.join(parts) + (' (ignored)' if self.ignore else ' (used)')
        status.values = [KeyValue(key='foreign_samples', value=str(self.foreign)),
                         KeyValue(key='non_increasing_stamps', value=str(self.stale)),
                         KeyValue(key='publishers_now', value=', '.join(self.publishers)),
                         KeyValue(key='publishers_when_crowded', value=', '.join(self.seen_crowded)),
                         KeyValue(key='ignored', value=str(self.ignore).lower())]
        return status

    def report(self) -> None:
        """Publish the guard's status on /diagnostics: every second while ERROR, then OK_REPORTS times OK."""
        if self.ok:
            if self.ok_reports >= OK_REPORTS:
                return
            self.ok_reports += 1
        else:
            self.ok_reports = 0
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self.pub_diag.publish(msg)
