"""trajectory_node: cmd_vel, reference/pose and reference/path of the core `Trajectory` in plant time.

Driven by joint_states: the sample stamped t_k (step k) makes it publish cmd_vel for t_k (if not yet
sent) and for t_k+1 (`lookahead_steps` ahead), so the controller has the reference of a step before the
step's measurement arrives. reference/pose at pose_rate_hz; reference/path once, transient local.
Time: with use_sim_time (lockstep) the stamp is the trajectory time; otherwise the first joint_states
stamp is t = 0.
Time scaling: the reference is checked against the limits and the motors (trajectory/scaling.py) with
the payload parameter; with trajectory.time_scaling auto it is slowed down along the same path (cmd_vel,
reference/pose and reference/path all follow the slowed reference), with off it is kept and a warning
gives the numbers.
Excitation on demand (trajectory.excitation always or auto; trajectory/excitation.py): the core's
multisine, at the gate of nodes/excitation.py `LiveGate`, is added to the cmd_vel it publishes, so the
controller follows it and the estimator pairs its samples with it (reference/pose and reference/path stay
the reference). In auto the gate follows `wants_excitation` in the estimator's /diagnostics status of this
namespace; with none heard for excitation_stale_s of stamp time it closes, and a warning says so once.
Once a second of stamp time its own /diagnostics status (its full name, e.g. /trajectory) gives the mode, the
gate, the wish heard and the seconds active. With off nothing of this exists: cmd_vel is the reference.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from sensor_msgs.msg import JointState

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.nodes import messages, process, ros_parameters, wire
from evarobot_lowlevel.nodes.excitation import WANTS_KEY, LiveGate
from evarobot_lowlevel.nodes.parameter_table import NODES, TRAJECTORY
from evarobot_lowlevel.nodes.qos import LATCHED_QOS, SLOW_QOS, STEP_QOS
from evarobot_lowlevel.trajectory.excitation import excitation_constants, excite
from evarobot_lowlevel.trajectory.scaling import scaled_trajectory


def header_stamp_ns(raw: bytes) -> int:
    """Stamp of a serialized message whose first field is a Time (CDR, either byte order); -1 if too short."""
    if len(raw) < 12:
        return -1
    order = 'little' if raw[1] & 1 else 'big'
    return int.from_bytes(raw[4:8], order, signed=True) * 1_000_000_000 + int.from_bytes(raw[8:12], order)

TABLE = NODES['trajectory']
MAX_PATH_POSES = 2000


class TrajectoryNode(Node):
    """Reference generator (figure eight, circle, line)."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters and publish reference/path."""
        super().__init__('trajectory', **kwargs)
        self.stamped = ros_parameters.declare(self, TRAJECTORY['use_stamped_cmd_vel'])
        self.lookahead = ros_parameters.declare(self, TRAJECTORY['lookahead_steps'])
        self.pose_rate_hz = ros_parameters.declare(self, TRAJECTORY['pose_rate_hz'])
        stale_s = ros_parameters.declare(self, TRAJECTORY['excitation_stale_s'])
        ros_parameters.declare_sections(self, TABLE.sections, runtime=TABLE.runtime)
        self.add_on_set_parameters_callback(ros_parameters.validator(self, TABLE.sections,
                                                                     runtime=TABLE.runtime))
        sc = ros_parameters.scenario_of(self, TABLE.sections)
        self.scenario = sc
        self.trajectory, self.check = scaled_trajectory(sc)
        if self.check.problems:
            log = self.get_logger().info if self.check.feasible else self.get_logger().warning
            log(self.check.message())
        self.period_ns = messages.period_ns(sc)
        self.pose_every_ns = messages.decimation(sc, self.pose_rate_hz) * self.period_ns
        self.sim_time = self.get_parameter('use_sim_time').value
        self.origin_ns: int | None = 0 if self.sim_time else None
        self.sent_ns = -1  # newest cmd_vel stamp sent
        self.published = 0
        self.pub_cmd = self.create_publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', STEP_QOS)
        self._publish_cmd = wire.raw_publisher(self.pub_cmd)
        self.pub_pose = self.create_publisher(PoseStamped, 'reference/pose', SLOW_QOS)
        self.pub_path = self.create_publisher(Path, 'reference/path', LATCHED_QOS)
        self.odom_frame = contract.frame_prefix(self.get_namespace()) + messages.ODOM_FRAME  # as /odom's
        self.cmd_encoder = wire.twist_stamped_encoder(messages.BASE_FRAME)
        # Only the stamp is needed: the first 12 bytes of the serialized message (see recorder_node).
        # The every-step measurement: joint_states, or driver/joint_states when those come slower.
        topic = messages.measurement_topic(ros_parameters.scenario_of(self, TABLE.sections))
        self.create_subscription(JointState, topic, self._on_joint_states, STEP_QOS, raw=True)
        self.exc: LiveGate | None = None
        if sc.trajectory.excitation != 'off':
            self._start_excitation(sc, stale_s)
        self.publish_path()

    def _start_excitation(self, sc, stale_s: float) -> None:
        """The gate, its /diagnostics status and, in auto, the estimator's status it listens to."""
        # The auto threshold is the estimator's (it sends its wish): not needed here.
        xc = excitation_constants(sc.trajectory, sc.limits, math.nan, sc.sim.control_period_s)
        self.exc = LiveGate(xc, sc.sim.control_period_s, stale_s)
        excite(0.0, 0.0, 0.0, 1.0, xc)  # load the compiled kernel now
        self.diag_every_ns = messages.decimation(sc, 1.0) * self.period_ns
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', SLOW_QOS)
        if self.exc.mode == 'auto':
            self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, SLOW_QOS)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if not contract.is_status_of(st.name, contract.ESTIMATOR_NODE, self.get_namespace()):
                continue  # another node's, or another robot's estimator
            wish = next((kv.value for kv in st.values if kv.key == WANTS_KEY), None)
            if wish in ('0', '1'):
                self.exc.hear(messages.ns_of(msg.header.stamp), wish == '1')

    def _on_joint_states(self, raw: bytes) -> None:
        t_ns = header_stamp_ns(raw)
        if t_ns < 0:
            return
        if self.origin_ns is None:
            self.origin_ns = t_ns
        # Reference of this step and `lookahead` steps ahead (skipping what was sent already).
        first = max(t_ns, self.sent_ns + self.period_ns) if self.sent_ns >= 0 else t_ns
        last = t_ns + self.lookahead * self.period_ns
        if first > last + self.period_ns * 1000:  # plant time went backwards (restart): start over
            first = t_ns
        stamp = first
        while stamp <= last:
            self.publish_cmd(stamp)
            stamp += self.period_ns
        rel_ns = t_ns - self.origin_ns
        if rel_ns % self.pose_every_ns == 0:
            self.publish_pose(t_ns)

    def publish_cmd(self, t_ns: int) -> None:
        """cmd_vel (v, w) of the reference at stamp t_ns."""
        t_s = (t_ns - self.origin_ns) * 1e-9
        _, _, _, v, w = self.trajectory.at(t_s)
        if self.exc is not None:
            if self.exc.step(t_ns):
                self.get_logger().warning(f'excitation auto: no estimator wish for {self.exc.stale_s:g} s of '
                                          'stamp time: the excitation is off until one comes')
            v, w = self.exc.apply(t_s, v, w)
            if (t_ns - self.origin_ns) % self.diag_every_ns == 0:
                self.pub_diag.publish(self.diagnostic(t_ns))
        if self.stamped:
            sec, nsec = divmod(t_ns, 1_000_000_000)
            self._publish_cmd(self.cmd_encoder.encode(sec, nsec, v, 0.0, 0.0, 0.0, 0.0, w))
        else:
            msg = Twist()
            msg.linear.x, msg.angular.z = v, w
            self.pub_cmd.publish(msg)
        self.sent_ns = t_ns
        self.published += 1

    def diagnostic(self, t_ns: int) -> DiagnosticArray:
        """The excitation's mode, gate, the estimator's wish heard and the seconds active so far."""
        exc = self.exc
        status = DiagnosticStatus(name=self.get_fully_qualified_name(),
                                  hardware_id=contract.hardware_id(self.get_namespace()))
        status.level = DiagnosticStatus.WARN if exc.stale else DiagnosticStatus.OK
        status.message = (f'excitation {exc.mode}: gate {exc.gate:.3f}, active {exc.active_s:.1f} s'
                          + (f', no estimator wish for {exc.stale_s:g} s: off' if exc.stale else ''))
        values = {'excitation': exc.mode, 'excitation_gate': f'{exc.gate:.9g}',
                  'excitation_active_s': f'{exc.active_s:.9g}', WANTS_KEY: str(int(exc.wanted)),
                  'estimator_heard': str(int(exc.heard_ns is not None and not exc.stale)),
                  'namespace': self.get_namespace()}
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        messages.set_stamp(msg.header.stamp, t_ns)
        return msg

    def _pose(self, t_s: float, stamp_ns: int) -> PoseStamped:
        x, y, yaw, _, _ = self.trajectory.at(t_s)
        msg = PoseStamped()
        messages.set_stamp(msg.header.stamp, stamp_ns)
        msg.header.frame_id = self.odom_frame
        msg.pose.position.x, msg.pose.position.y = x, y
        messages.yaw_quaternion(msg.pose.orientation, yaw)
        return msg

    def publish_pose(self, t_ns: int) -> None:
        """reference/pose at stamp t_ns."""
        self.pub_pose.publish(self._pose((t_ns - self.origin_ns) * 1e-9, t_ns))

    def publish_path(self) -> None:
        """reference/path: one lap of the eight or circle, the run's length of a line."""
        tp = self.scenario.trajectory
        if tp.kind == 'eight':
            length_s = tp.period_s
        elif tp.kind == 'circle' and tp.speed_mps > 0:
            length_s = 2.0 * math.pi * tp.radius_m / tp.speed_mps
        else:
            length_s = self.scenario.sim.duration_s
        length_s = min(length_s, self.scenario.sim.duration_s) if tp.kind == 'line' else length_s
        if tp.kind != 'line':
            length_s *= self.trajectory.time_stretch  # one lap of the slowed-down reference
        n = max(2, min(MAX_PATH_POSES, int(length_s / 0.05) + 1))
        path = Path()
        path.header.frame_id = self.odom_frame
        path.poses = [self._pose(length_s * i / (n - 1), 0) for i in range(n)]
        self.pub_path.publish(path)


def main(args: list[str] | None = None) -> None:
    """Console script `trajectory_node`."""
    process.run_node(TrajectoryNode, args)


if __name__ == '__main__':
    main()
