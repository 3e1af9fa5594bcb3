"""CommandGuard: which wheel_voltage_cmd the plant applies, and who else publishes on the plant's topics.

A command is applied only when it is well formed and comes while the expected node is its only publisher:

* layout: exactly the documented one (nodes/messages.py): one dimension labelled ``VOLTAGE_CMD_LABEL``,
  ``data = [left_V, right_V, stamp_sec, stamp_nanosec]``, the stamp whole non-negative numbers
  (nanoseconds below 1e9);
* voltages finite and within +-motor.supply_voltage_v;
* publisher: every `watch_period_s` (0.1 s of wall time) the guard reads the publishers of
  wheel_voltage_cmd and of joint_states from the ROS graph (`get_publishers_info_by_topic`). On
  wheel_voltage_cmd only `command_publisher` (default: the controller of the plant's namespace) may
  publish; on joint_states only the plant. Any other publisher is a stranger, named with its node and
  its GID on /diagnostics (status ``<plant>: command guard``, ERROR) at once, and the status
  is OK again at the first look after it has gone.

While a stranger publishes on wheel_voltage_cmd every command is dropped (the graph's default executor,
the EventsExecutor, gives no per-message publisher GID, nodes/guard.py), so none of the stranger's is
applied. While a stranger publishes on either topic the plant holds 0 V (the safe state) and steps on its
own at its pace (`stepping()`), since the controller ignores joint_states then: the plant never freezes.
Every dropped command is counted by reason (`dropped_<reason>` in the plant's /diagnostics).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.nodes import messages, ros_parameters, wire
from evarobot_lowlevel.nodes.qos import SLOW_QOS
from evarobot_lowlevel.nodes.guard import describe_publisher, node_fqn, publisher_counter
from evarobot_lowlevel.nodes.parameter_table import COMMAND_GUARD

REASONS = ('malformed', 'non_finite', 'over_supply', 'stranger')
GRACE_S = 0.5  # the plant steps on its own this long after the last stranger went (the other nodes' guards
# look at the graph every 0.1 s too)


UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'  # rmw's node name of an endpoint whose participant has not said it yet
UNNAMED_GRACE_S = 0.3  # so long an unnamed publisher is taken for one whose name is still on its way


class PublisherWatch:
    """The publishers of one topic other than the one expected node."""

    def __init__(self, node: Node, topic: str, expected_fqn: str) -> None:
        """Watch `topic` (resolved in the node's namespace); `expected_fqn` is the one node allowed."""
        self.node = node
        self.topic = node.resolve_topic_name(topic)
        self.expected = expected_fqn
        self.strangers: list[str] = []
        self.count = 0  # publishers at the latest look
        self._unnamed: dict[bytes, float] = {}  # GID -> when first seen without its node's name

    def look(self) -> bool:
        """Read the graph; True when the strangers changed."""
        infos = [i for i in self.node.get_publishers_info_by_topic(self.topic) if not self._naming(i)]
        self.count = len(infos)
        mine = [i for i in infos if node_fqn(i) == self.expected]
        others = [i for i in infos if node_fqn(i) != self.expected]
        # Two nodes under the expected name: no telling which is the right one, both are named.
        strangers = sorted(describe_publisher(i) for i in others + (mine if len(mine) > 1 else []))
        changed = strangers != self.strangers
        self.strangers = strangers
        return changed


    def _naming(self, info) -> bool:
        """A publisher DDS knows but whose node's name has not come yet (rmw's _NODE_NAME_UNKNOWN_): not a
        stranger during its first UNNAMED_GRACE_S (the expected node itself looks so for a moment at its
        start); one that stays unnamed (a bare DDS writer) is a stranger after that."""
        if info.node_name != UNKNOWN_NODE_NAME:
            return False
        now = time.monotonic()
        first = self._unnamed.setdefault(bytes(info.endpoint_gid[:16]), now)
        return now - first < UNNAMED_GRACE_S


def _layout_values(msg) -> tuple | None:
    """data of a wheel_voltage_cmd deserialized the slow way, None unless its layout is the documented one."""
    dims = msg.layout.dim
    if len(dims) != 1 or dims[0].label != messages.VOLTAGE_CMD_LABEL or dims[0].size != 4 or len(msg.data) != 4:
        return None
    return tuple(msg.data)


class CommandGuard:
    """`check(raw)` -> (left V, right V, stamp ns) of a command to apply, or None (dropped, counted)."""

    def __init__(self, node: Node, supply_voltage_v: float, on_change: Callable[[bool], None] | None = None) -> None:
        """Declare the guard's parameters, watch the publishers, report once a second on /diagnostics."""
        self.node = node
        self.supply_v = float(supply_voltage_v)
        ns = node.get_namespace().rstrip('/')
        expected = ros_parameters.declare(node, COMMAND_GUARD['command_publisher'])
        self.expected_cmd = expected if expected.startswith('/') else f'{ns}/{expected}'
        watch_s = ros_parameters.declare(node, COMMAND_GUARD['guard.watch_period_s'])
        self.cmd_watch = PublisherWatch(node, 'wheel_voltage_cmd', self.expected_cmd)
        self._count_cmd_publishers = publisher_counter(node, self.cmd_watch.topic)
        self.js_watch = PublisherWatch(node, 'joint_states', node.get_fully_qualified_name())
        self.decoder = wire.Decoder(wire.multi_array_layout(messages.VOLTAGE_CMD_LABEL, 4), Float64MultiArray,
                                    [('data',)], _layout_values)
        self.dropped = dict.fromkeys(REASONS, 0)
        self.accepted = 0
        self._logged_s = -math.inf
        self.on_change = None
        self.last_crowded_s = -math.inf
        self.pub_diag = node.create_publisher(DiagnosticArray, '/diagnostics', SLOW_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.watch_timer = node.create_timer(watch_s, self.watch, clock=steady)
        self.report_timer = node.create_timer(1.0, self.report, clock=steady)
        self.watch()
        self.on_change = on_change

    # ---- publishers -------------------------------------------------------------------------------------
    @property
    def crowded(self) -> bool:
        """A stranger publishes on wheel_voltage_cmd or joint_states (at the latest look)."""
        return bool(self.cmd_watch.strangers or self.js_watch.strangers)

    def stepping(self) -> bool:
        """The plant steps on its own: a stranger is there, or went less than GRACE_S ago."""
        return self.crowded or time.monotonic() - self.last_crowded_s < GRACE_S

    def watch(self) -> None:
        """Look at the publishers; say at once when the strangers changed."""
        changed = self.cmd_watch.look() | self.js_watch.look()
        if self.crowded:
            self.last_crowded_s = time.monotonic()
        if not changed:
            return
        log = self.node.get_logger()
        for watch in (self.cmd_watch, self.js_watch):
            if watch.strangers:
                log.error(f'{watch.topic}: published by {", ".join(watch.strangers)} besides the expected '
                          'node: no command is applied (0 V) while it stays')
        if not self.crowded:
            log.info('no stranger publishes on wheel_voltage_cmd or joint_states any more')
        self.report()
        if self.on_change is not None:
            self.on_change(self.crowded)

    # ---- commands ---------------------------------------------------------------------------------------
    def check(self, raw: bytes) -> tuple[float, float, int] | None:
        """The command of a raw wheel_voltage_cmd if it is to be applied, else None (counted by reason)."""
        data = self.decoder.decode(raw)
        reason = self._refusal(data)
        if reason is not None:
            self.dropped[reason] += 1
            now = time.monotonic()
            if now - self._logged_s >= 1.0:  # once a second (cheaper than the logger's throttle at 1 kHz)
                self._logged_s = now
                self.node.get_logger().warning(f'wheel_voltage_cmd dropped ({reason}; {self.dropped_total} so far)')
            return None
        self.accepted += 1
        left, right, sec, nsec = data
        return float(left), float(right), int(sec) * 1_000_000_000 + int(nsec)

    def _refusal(self, data: tuple | None) -> str | None:
        if data is None or len(data) != 4:
            return 'malformed'
        left, right, sec, nsec = data
        if not messages.finite(left, right):
            return 'non_finite'
        if not (messages.finite(sec, nsec) and sec >= 0 and 0 <= nsec < 1e9 and sec == int(sec) and nsec == int(nsec)):
            return 'malformed'
        if abs(left) > self.supply_v or abs(right) > self.supply_v:
            return 'over_supply'
        if self._count_cmd_publishers() != self.cmd_watch.count:
            self.watch()  # a publisher came since the last look: look now, before anything of it is applied
        if self.cmd_watch.strangers:
            return 'stranger'
        return None

    @property
    def dropped_total(self) -> int:
        """Commands dropped so far."""
        return sum(self.dropped.values())

    def values(self) -> dict[str, str]:
        """Counts for the plant's /diagnostics status."""
        return {'commands_applied': str(self.accepted), 'commands_dropped': str(self.dropped_total),
                **{f'dropped_{r}': str(n) for r, n in self.dropped.items()}}

    # ---- report -----------------------------------------------------------------------------------------
    def status(self) -> DiagnosticStatus:
        """ERROR while a stranger publishes, else OK; the strangers named, the drops counted."""
        status = DiagnosticStatus(name=f'{self.node.get_fully_qualified_name()}: command guard',
                                  hardware_id=contract.hardware_id(self.node.get_namespace()))
        parts = [f'{w.topic} also published by {", ".join(w.strangers)}'
                 for w in (self.cmd_watch, self.js_watch) if w.strangers]
        status.level = DiagnosticStatus.ERROR if parts else DiagnosticStatus.OK
        drops = f'{self.dropped_total} commands dropped'
        status.message = ('; '.join(parts) + f': 0 V ({drops})') if parts else f'one publisher each ({drops})'
        status.values = [KeyValue(key=k, value=v) for k, v in {
            **self.values(), 'expected_command_publisher': self.expected_cmd,
            'strangers_wheel_voltage_cmd': ', '.join(self.cmd_watch.strangers),
            'strangers_joint_states': ', '.join(self.js_watch.strangers)}.items()]
        return status

    def report(self) -> None:
        """Publish the guard's status on /diagnostics."""
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [self.status()]
        self.pub_diag.publish(msg)
