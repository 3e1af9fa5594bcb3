"""controller_node: one core PI step (`WheelController`) per joint_states message.

Subscribes joint_states and, as diff_drive_controller names them, cmd_vel (TwistStamped, or Twist with
use_stamped_cmd_vel: false) and cmd_vel_unstamped (Twist), both at once: whoever publishes is followed,
the newest command wins. Publishes wheel_voltage_cmd stamped with the joint_states stamp (see
nodes/messages.py) and wheel_speed_reference.

Time of a command: its stamp when that is on the graph's clock (within cmd_vel_stamp_tolerance_s of the
newest joint_states stamp), otherwise its arrival on the graph's clock: a Twist, a zero stamp, or a teleop
stamping with wall time while the graph runs on sim time. A command older than cmd_vel_timeout_s brakes
the robot to rest within the acceleration limits.

When joint_states come slower than the control period or with jittered stamps, the PI takes the
driver's every-step stream, driver/joint_states, as the PI of a real robot runs on its driver.
In lockstep (sync_cmd_vel) the PI step of joint_states stamped t uses the cmd_vel stamped t, waiting
for it up to cmd_vel_wait_s when the trajectory has been publishing ahead.

Feedforward (controller.feedforward nominal or adaptive): once a second on /diagnostics, status
named by this node's full name (`/controller`, `/robot1/controller`), which model the feedforward uses (payload, J_t, d) and why. In adaptive
mode it takes m, com.x = -d, izz = J_t from estimator/inertia and the standard deviations, excitation and
change count from the estimator's /diagnostics status of this namespace (`/estimator`, `/robot1/estimator`;
interfaces/contract.py, status names).
"""

from __future__ import annotations

import collections

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import InertiaStamped, Twist, TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from evarobot_lowlevel.control.controller import WheelController
from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.nodes import messages, process, ros_parameters, wire
from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS
from evarobot_lowlevel.nodes.guard import JointStatesGuard
from evarobot_lowlevel.nodes.input_loss import LostInput
from evarobot_lowlevel.nodes.logs import RepeatedLog
from evarobot_lowlevel.nodes.parameter_table import CONTROLLER, NODES
from evarobot_lowlevel.nodes.warm import controller_start_state, start_reference, warm_controller


class CmdVelBuffer:
    """cmd_vel samples by stamp; `at(t)` is the newest one stamped at or before t."""

    def __init__(self, maxlen: int = 4096) -> None:
        """Empty buffer."""
        self.items: collections.deque[tuple[int, float, float]] = collections.deque(maxlen=maxlen)

    def add(self, t_ns: int, v: float, w: float) -> None:
        """Add a sample (out-of-order samples are dropped)."""
        if self.items and t_ns < self.items[-1][0]:
            return
        self.items.append((t_ns, v, w))

    @property
    def newest_ns(self) -> int | None:
        """Stamp of the newest sample."""
        return self.items[-1][0] if self.items else None

    def at(self, t_ns: int) -> tuple[int, float, float] | None:
        """Newest sample stamped <= t_ns (older ones are discarded)."""
        items = self.items
        found = None
        while items and items[0][0] <= t_ns:
            found = items.popleft()
        if found is not None:
            items.appendleft(found)
        return found


TABLE = NODES['controller']
STAMP_TOLERANCE_S = contract.STAMP_TOLERANCE_S  # default: a cmd_vel stamp this far from the graph's time is another clock's


def cmd_vel_subscription(node: Node, stamped: bool, callback, now_ns=None,
                         tolerance_s: float = STAMP_TOLERANCE_S, qos=STEP_QOS,
                         lost: LostInput | None = None, input_ns=None) -> None:
    """Subscribe cmd_vel (TwistStamped, raw fast path of nodes/wire.py; Twist if not `stamped`) and
    cmd_vel_unstamped (Twist); callback(t_ns or None, v, w). `lost` lists both in its counts.

    t_ns is None (time it by arrival) for a Twist, or a stamp more than `tolerance_s` from now_ns() (default:
    the node's clock) and from input_ns() if given (the time of the input a node that may lag is reading),
    i.e. a stamp on another clock than the graph's; a zero stamp is such one on a wall-clock graph.

    A zero stamp is plant time 0 on a sim-time graph: the trajectory's first cmd_vel. Timed by arrival, it
    took the clock's time when it was read: seconds late for a node that started behind its graph, whose
    later cmd_vel (stamped before it) were then dropped as out of order, and that node's first seconds of
    samples were paired with the first reference (a live estimator's robot mass 0.4 kg low, and a later
    2 -> 8 kg change missed, in a loaded CI run).
    """
    now = now_ns or messages.clock_ns_reader(node.get_clock())
    tolerance_ns = tolerance_s * 1e9

    def on_clock(t_ns: int) -> bool:
        return abs(t_ns - now()) <= tolerance_ns or (input_ns is not None and abs(t_ns - input_ns()) <= tolerance_ns)
    if stamped:
        decode = wire.twist_stamped_decoder(messages.BASE_FRAME).decode

        def on_raw(raw: bytes) -> None:
            sec, nsec, v, w = decode(raw)
            t_ns = sec * 1_000_000_000 + nsec
            callback(t_ns if on_clock(t_ns) else None, v, w)

        node.create_subscription(TwistStamped, 'cmd_vel', on_raw, qos, raw=True,
                                 event_callbacks=lost.events('cmd_vel') if lost else None)
    else:
        node.create_subscription(Twist, 'cmd_vel', lambda m: callback(None, m.linear.x, m.angular.z), qos,
                                 event_callbacks=lost.events('cmd_vel') if lost else None)
    node.create_subscription(Twist, 'cmd_vel_unstamped', lambda m: callback(None, m.linear.x, m.angular.z), qos,
                             event_callbacks=lost.events('cmd_vel_unstamped') if lost else None)


class ControllerNode(Node):
    """Wheel-speed PI controller of the Evarobot."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters, start bumplessly at the trajectory's initial velocity."""
        super().__init__('controller', **kwargs)
        self.cmd_vel_timeout_s = ros_parameters.declare(self, CONTROLLER['cmd_vel_timeout_s'])
        self.stamped = ros_parameters.declare(self, CONTROLLER['use_stamped_cmd_vel'])
        self.tolerance_s = ros_parameters.declare(self, CONTROLLER['cmd_vel_stamp_tolerance_s'])
        self.sync = ros_parameters.declare(self, CONTROLLER['sync_cmd_vel'])
        self.wait_s = ros_parameters.declare(self, CONTROLLER['cmd_vel_wait_s'])
        self.bumpless = ros_parameters.declare(self, CONTROLLER['bumpless_start'])
        ros_parameters.declare_sections(self, TABLE.sections, runtime=TABLE.runtime)
        sc = ros_parameters.scenario_of(self, TABLE.sections)
        self.add_on_set_parameters_callback(
            ros_parameters.validator(self, TABLE.sections, runtime=TABLE.runtime))
        self.add_post_set_parameters_callback(self._on_params_set)
        ctrl = sc.controller_params()
        state = None
        if self.bumpless:
            state = controller_start_state(sc, start_reference(sc))
        self.controller = WheelController(ctrl, state)
        warm_controller(ctrl, state)  # load the compiled kernels now
        self.cmd = CmdVelBuffer()
        self.rejected = 0
        self.steps = 0
        self.waits = 0
        self.pending: tuple[int, float, float] | None = None  # (stamp ns, vel_l, vel_r) waiting for cmd_vel
        self.last_was_synced = False
        self.graph_ns: int | None = None  # newest joint_states stamp: the graph's time
        self.arrival_timed = 0  # commands timed by their arrival
        # Conditions that last (an idle robot brakes every step): logged at once, then rarer, counted.
        warn = self.get_logger().warning
        self.log_timeout = RepeatedLog(warn, 'cmd_vel timed out: braking to rest')
        self.log_late = RepeatedLog(warn, 'cmd_vel for this step did not come: using the latest')
        self.log_not_finite = RepeatedLog(warn, 'cmd_vel is not finite: ignored')

        self.robot_mass_kg = sc.robot.mass_kg
        self.diag_every = messages.decimation(sc, 1.0)
        self.last_estimate_ns: int | None = None
        self.estimates_used = 0
        self.pub_diag = None
        if sc.controller.feedforward != 'none':
            self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', SLOW_QOS)
        if sc.controller.feedforward == 'adaptive':
            self.create_subscription(InertiaStamped, 'estimator/inertia', self._on_inertia, SLOW_QOS)
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, SLOW_QOS)
        self.pub_cmd = self.create_publisher(Float64MultiArray, 'wheel_voltage_cmd', STEP_QOS)
        self.pub_ref = self.create_publisher(JointState, 'wheel_speed_reference', STEP_QOS)
        self._publish_cmd, self._publish_ref = wire.raw_publisher(self.pub_cmd), wire.raw_publisher(self.pub_ref)
        cmd_vel_subscription(self, self.stamped, self._on_cmd_vel, now_ns=self.now_ns, tolerance_s=self.tolerance_s)
        self.guard = JointStatesGuard(self)  # one trusted publisher, increasing stamps
        self.js_decoder = wire.joint_state_decoder(messages.JOINT_NAMES)
        self.create_subscription(JointState, messages.measurement_topic(sc), self._on_joint_states, STEP_QOS,
                                 raw=True)
        self.cmd_encoder = wire.multi_array_encoder(messages.VOLTAGE_CMD_LABEL, 4)
        self.ref_encoder = wire.Encoder(wire.layouts.joint_state('', messages.JOINT_NAMES, 0, 2, 0),
                                        [('header.stamp.sec', 'header.stamp.nanosec'), ('velocity',)])
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.wait_timer = self.create_timer(max(self.wait_s, 1e-4), self._on_wait_timeout, clock=self.steady)
        self.wait_timer.cancel()

    def _on_inertia(self, msg: InertiaStamped) -> None:
        t_ns = messages.ns_of(msg.header.stamp)
        dt_s = (t_ns - self.last_estimate_ns) * 1e-9 if self.last_estimate_ns is not None else 0.0
        if dt_s < 0.0:
            return  # older than the last one
        self.last_estimate_ns = t_ns
        payload = max(msg.inertia.m - self.robot_mass_kg, 0.0)
        self.controller.estimate(payload, msg.inertia.izz, -msg.inertia.com.x, dt_s)
        self.estimates_used += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if not contract.is_status_of(st.name, contract.ESTIMATOR_NODE, self.get_namespace()):
                continue  # another node's, or another robot's estimator
            values = {kv.key: kv.value for kv in st.values}
            try:
                self.controller.estimate_health(float(values['mass_std_kg']), float(values['inertia_std_kg_m2']),
                                                float(values['d_std_m']), float(values['excitation']),
                                                int(values['changes_detected']), values.get('mode') == 'paper')
            except (KeyError, ValueError):
                self.get_logger().warning('estimator diagnostics without standard deviations: ignored',
                                          throttle_duration_sec=10.0)

    def publish_diagnostics(self, t_ns: int) -> None:
        """Which model the feedforward uses now (status named by the node's full name, e.g. /controller)."""
        used = self.controller.model_in_use()
        status = DiagnosticStatus(name=self.get_fully_qualified_name(),
                                  hardware_id=contract.hardware_id(self.get_namespace()))
        status.level = DiagnosticStatus.OK
        status.message = (f"feedforward {used['feedforward']} from {used['source']}: payload "
                          f"{used['payload_kg']:.3f} kg, J_t {used['inertia_kg_m2']:.4f} kg m2, d {used['d_m']:.4f} m, gain {used['gain']:.2f}")
        values = {**{k: (f'{v:.9g}' if isinstance(v, float) else str(v)) for k, v in used.items()},
                  'namespace': self.get_namespace(), 'estimates_received': str(self.estimates_used)}
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        messages.set_stamp(msg.header.stamp, t_ns)
        self.pub_diag.publish(msg)

    def _on_params_set(self, params: list) -> None:
        if any(p.name.startswith(('controller.', 'limits.')) for p in params):
            sc = ros_parameters.scenario_of(self, TABLE.sections)
            self.controller.set_params(sc.controller_params())
            self.get_logger().info('controller parameters changed')

    def now_ns(self) -> int:
        """The graph's time: the newest joint_states stamp (the node's clock before the first one)."""
        return self.graph_ns if self.graph_ns is not None else self.get_clock().now().nanoseconds

    def _on_cmd_vel(self, t_ns: int | None, v: float, w: float) -> None:
        if not messages.finite(v, w):
            self.rejected += 1
            self.log_not_finite(detail=f'({v}, {w})')
            return
        if t_ns is None:  # timed by arrival; never before the newest command, so it is not dropped
            self.arrival_timed += 1
            t_ns = max(self.now_ns(), self.cmd.newest_ns or 0)
        self.cmd.add(t_ns, v, w)
        pending = self.pending
        if pending is not None and t_ns >= pending[0]:
            self.pending = None
            self.wait_timer.cancel()
            self._step(pending)

    def _on_joint_states(self, raw: bytes) -> None:
        if not self.guard.accept():
            return
        sample = self.js_decoder.decode(raw)
        if sample is None:
            return
        if self.pending is not None:  # a newer step came: the old one will not be answered any more
            self.pending = None
            self.wait_timer.cancel()
        step = (sample[0] * 1_000_000_000 + sample[1], sample[2], sample[3])
        if not self.guard.accept_stamp(step[0]):
            return
        if self.graph_ns is None or step[0] > self.graph_ns:
            self.graph_ns = step[0]
        newest = self.cmd.newest_ns
        if self.sync and (self.last_was_synced or self.steps == 0) and (newest is None or newest < step[0]):
            self.pending = step
            self.waits += 1
            self.wait_timer.reset()
            return
        self._step(step)

    def _on_wait_timeout(self) -> None:
        self.wait_timer.cancel()
        pending, self.pending = self.pending, None
        if pending is not None:
            self.log_late(pending[0] * 1e-9)
            self._step(pending)

    def _step(self, step: tuple[int, float, float]) -> None:
        t_ns, vel_l, vel_r = step
        sample = self.cmd.at(t_ns)
        self.last_was_synced = sample is not None and sample[0] == t_ns
        if sample is None or t_ns - sample[0] > self.cmd_vel_timeout_s * 1e9:
            v, w = 0.0, 0.0  # no or stale cmd_vel: brake within the acceleration limits
            if sample is not None:
                self.log_timeout(t_ns * 1e-9, detail=f'no command for {self.cmd_vel_timeout_s:g} s')
        else:
            v, w = sample[1], sample[2]
            self.log_timeout.clear()
        e_r, e_l, ref_r, ref_l = self.controller.step(v, w, vel_r, vel_l)
        if self.pub_diag is not None and self.steps % self.diag_every == 0:
            self.publish_diagnostics(t_ns)
        self.steps += 1
        sec, nsec = divmod(t_ns, 1_000_000_000)
        # wheel_voltage_cmd = [left, right, stamp_sec, stamp_nanosec] (nodes/messages.py)
        self._publish_cmd(self.cmd_encoder.encode(e_l, e_r, float(sec), float(nsec)))
        self._publish_ref(self.ref_encoder.encode(sec, nsec, ref_l, ref_r))


def main(args: list[str] | None = None) -> None:
    """Console script `controller_node`."""
    process.run_node(ControllerNode, args)


if __name__ == '__main__':
    main()
