"""JointStatesGuard: the controller and the estimator trust only one publisher of joint_states.

The first publisher heard (by its DDS publisher GID) is the plant. Samples from any other publisher, and
samples whose stamp does not increase, raise a diagnostics ERROR on /diagnostics and are ignored
(`guard.ignore_suspect_joint_states`, default true). If the trusted publisher falls silent for
`guard.relock_s` of wall time, the next publisher heard is trusted instead (a restarted plant), with a
warning. This stops accidents and naive forgeries on a shared DDS domain; keeping hostile nodes out is
DDS security's job (SROS2, see docs/security.md).
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from evarobot_lowlevel.nodes import common


def _gid(info: object) -> bytes | None:
    """The publisher GID from rclpy's MessageInfo, as bytes."""
    gid = info.get('publisher_gid') if isinstance(info, dict) else None
    if not gid:
        return None
    data = gid.get('data') if isinstance(gid, dict) else gid
    try:
        return bytes(data)
    except TypeError:
        return repr(data).encode()


class JointStatesGuard:
    """`accept(info)` before decoding and `accept_stamp(t_ns)` after; counts and reports what it ignored."""

    def __init__(self, node: Node) -> None:
        """Declare the guard parameters and start the 1 Hz /diagnostics report."""
        self.node = node
        self.ignore = common.declare(node, 'guard.ignore_suspect_joint_states', True,
                                     'ignore joint_states from a second publisher or with a stamp that does not '
                                     'increase (they are reported as a diagnostics ERROR either way)')
        self.relock_s = common.declare(node, 'guard.relock_s', 2.0, 'wall seconds of silence of the trusted '
                                       'joint_states publisher before another one is trusted', low=0.1, high=3600.0)
        self.trusted: bytes | None = None
        self.last_heard = 0.0
        self.last_ns: int | None = None
        self.foreign = 0
        self.stale = 0
        self.relocks = 0
        self.publishers: set[bytes] = set()
        self._reported = (0, 0)
        self.pub_diag = node.create_publisher(DiagnosticArray, '/diagnostics', common.SLOW_QOS)
        self.timer = node.create_timer(1.0, self.report, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def accept(self, info: object) -> bool:
        """Whether a sample from the publisher in `info` (rclpy MessageInfo) is to be used."""
        gid = _gid(info)
        if gid is None:
            return True
        now = time.monotonic()
        if self.trusted is None or (gid != self.trusted and now - self.last_heard > self.relock_s):
            if self.trusted is not None:
                self.relocks += 1
                self.node.get_logger().warning('joint_states: the trusted publisher fell silent; trusting another')
                self.last_ns = None
            self.trusted = gid
        self.publishers.add(gid)
        if gid == self.trusted:
            self.last_heard = now
            return True
        self.foreign += 1
        if self.foreign == 1:
            self.node.get_logger().error('joint_states: a second publisher'
                                         + (': its samples are ignored' if self.ignore else ''))
        return not self.ignore

    def accept_stamp(self, t_ns: int) -> bool:
        """Whether a sample stamped `t_ns` is to be used (stamps must increase)."""
        if self.last_ns is not None and t_ns <= self.last_ns:
            self.stale += 1
            if self.stale == 1:
                self.node.get_logger().error('joint_states: stamp does not increase'
                                             + (': sample ignored' if self.ignore else ''))
            return not self.ignore
        self.last_ns = t_ns
        return True

    @property
    def ok(self) -> bool:
        """No suspect sample so far."""
        return not self.foreign and not self.stale

    def status(self) -> DiagnosticStatus:
        """ERROR while suspect samples arrive (or ever did), else OK."""
        status = DiagnosticStatus(name=f'evarobot: joint_states guard ({self.node.get_name()})',
                                  hardware_id='evarobot')
        if self.ok:
            status.level = DiagnosticStatus.OK
            status.message = 'one publisher, increasing stamps'
        else:
            status.level = DiagnosticStatus.ERROR
            parts = []
            if self.foreign:
                parts.append(f'{self.foreign} samples from a second publisher')
            if self.stale:
                parts.append(f'{self.stale} samples whose stamp does not increase')
            status.message = ', '.join(parts) + (' (ignored)' if self.ignore else ' (used)')
        status.values = [KeyValue(key='foreign_samples', value=str(self.foreign)),
                         KeyValue(key='non_increasing_stamps', value=str(self.stale)),
                         KeyValue(key='publishers_seen', value=str(len(self.publishers))),
                         KeyValue(key='publishers_now', value=str(self.node.count_publishers('joint_states'))),
                         KeyValue(key='ignored', value=str(self.ignore).lower())]
        return status

    def report(self) -> None:
        """Publish the guard's ERROR status on /diagnostics (every second while there is one)."""
        if self.ok:
            return
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self.pub_diag.publish(msg)
