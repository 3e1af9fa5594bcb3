"""estimator_node: the core payload / inertia estimator, one update per joint_states sample.

Subscribes joint_states at whatever rate and stamps they come (the intervals come from the stamps),
cmd_vel (the reference the robust mode needs; each joint_states sample is paired with the cmd_vel of
its stamp, and waits for it while cmd_vel still comes: `reference_late` counts the samples left out
without it, after reference_wait_s of free time with no cmd_vel: wall time outside its own callbacks, its
process running; nodes/free_time.py) and wheel_voltage (applied armature voltage,
every control period: samples without effort get their torque from its mean since the previous sample
and the motor model). Publishes
estimator/inertia (m, com.x = -d, izz = J_t), estimator/payload_mass, estimator/prediction_error (e_v in
linear.x, e_w in angular.z) every 1/estimator.publish_rate_hz of stamp time and /diagnostics once a
second, with the velocity method, the input rate, the warnings of estimation.sensors and whether the
estimate wants the excitation (`wants_excitation`: the offline loop's rule on this estimator's state,
sim/wish.py `EstimatorWish`; the trajectory node's gate in trajectory.excitation auto). Service
estimator/reset.

The estimator is outside the lockstep loop and may fall behind its input: its every-step subscriptions
keep every sample received, and what is lost is counted per topic (`lost_<topic>` in /diagnostics, a
WARN and a logged error; nodes/input_loss.py, without DDS's sample-lost event). `joint_states_missing`, and
with it `lost_joint_states`, counts the samples missing by their stamps at joint_states.rate_hz (the rate
the core's stamp filter assumes too) from the first sample read (`joint_states_first_stamp_ns`; a reader
that matched its writer late never sees the samples before it): exact for a regular stream; a wrong rate_hz or stamps jittered by more than about a
third of a period make it count samples that were never sent. joint_states that stop while cmd_vel still
comes (`joint_states_silence_s` of wall time) are a logged error and count in `joint_states_silences`: DDS
reports nothing when it stops delivering a reader's input (README, Known limits).
"""

from __future__ import annotations

import collections

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import InertiaStamped, TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import Trigger

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.estimation.estimator import Estimate, Estimator
from evarobot_lowlevel.sim.wish import EstimatorWish
from evarobot_lowlevel.estimation.sensors import sensor_report
from evarobot_lowlevel.model_check.live import LiveCheck
from evarobot_lowlevel.model_check.signals import model_armature, torque_per_a
from evarobot_lowlevel.nodes import messages, process, ros_parameters, wire
from evarobot_lowlevel.nodes.qos import SLOW_QOS
from evarobot_lowlevel.nodes.guard import JointStatesGuard
from evarobot_lowlevel.nodes.controller_node import CmdVelBuffer, cmd_vel_subscription
from evarobot_lowlevel.nodes.excitation import WANTS_KEY
from evarobot_lowlevel.nodes.free_time import FreeTime
from evarobot_lowlevel.nodes.input_loss import BEHIND_QOS, InputSilence, LostInput
from evarobot_lowlevel.nodes.parameter_table import ESTIMATOR, NODES
from evarobot_lowlevel.nodes.warm import warm_estimator


def _fmt(value: float) -> str:
    return f'{float(value):.9g}'

TABLE = NODES['estimator']


class EstimatorNode(Node):
    """Payload, inertia and CoM estimator of the Evarobot."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters and start from the nominal robot."""
        super().__init__('estimator', **kwargs)
        self.stamped = ros_parameters.declare(self, ESTIMATOR['use_stamped_cmd_vel'])
        self.max_pending = ros_parameters.declare(self, ESTIMATOR['max_pending'])
        self.reference_wait_s = ros_parameters.declare(self, ESTIMATOR['reference_wait_s'])
        self.silence_s = ros_parameters.declare(self, ESTIMATOR['joint_states_silence_s'])
        self.diag_rate_hz = ros_parameters.declare(self, ESTIMATOR['diagnostics_rate_hz'])
        ros_parameters.declare_sections(self, TABLE.sections, runtime=TABLE.runtime)
        self.add_on_set_parameters_callback(ros_parameters.validator(self, TABLE.sections,
                                                                     runtime=TABLE.runtime))
        self.add_post_set_parameters_callback(self._on_params_set)
        self._build()
        self.cmd = CmdVelBuffer()
        # (stamp ns, sample, wheel_voltage sums, arrival in free seconds)
        self.pending: collections.deque[tuple[int, tuple, tuple[float, float, int], float]] = collections.deque()
        self.free = FreeTime()  # the waits count only time this node was free to read its input
        self.last_cmd_free_s = 0.0  # when the latest cmd_vel came (free seconds)
        self.reference_late = 0  # samples left out: the cmd_vel of their stamp did not come in reference_wait_s
        self.volt = [0.0, 0.0, 0]  # wheel_voltage sums since the last joint_states, and their count
        self.last_estimate: Estimate | None = None
        self.last_stamp_ns = 0
        self.arrival_timed = 0  # cmd_vel without a usable stamp, timed by arrival
        self.prev_js_ns: int | None = None
        self.first_js_ns: int | None = None  # the stamp of the first joint_states sample read (the count's start)
        self.js_missing = 0

        self.pub_inertia = self.create_publisher(InertiaStamped, 'estimator/inertia', SLOW_QOS)
        self.pub_mass = self.create_publisher(Float64, 'estimator/payload_mass', SLOW_QOS)
        self.pub_err = self.create_publisher(TwistStamped, 'estimator/prediction_error', SLOW_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', SLOW_QOS)
        self.guard = JointStatesGuard(self)  # one trusted publisher, increasing stamps
        self.js_decoder = wire.joint_state_decoder(messages.JOINT_NAMES)
        self.lost = LostInput(self)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, BEHIND_QOS, raw=True,
                                 event_callbacks=self.lost.events('joint_states'))
        self.lost.count_from('joint_states', lambda: self.js_missing)  # by their stamps (nodes/input_loss.py)
        self.volt_decoder = wire.multi_array_decoder('wheel', 2)
        self.create_subscription(Float64MultiArray, 'wheel_voltage', self._on_voltage, BEHIND_QOS, raw=True,
                                 event_callbacks=self.lost.events('wheel_voltage'))
        cmd_vel_subscription(self, self.stamped, self._on_cmd_vel, qos=BEHIND_QOS, lost=self.lost,
                             input_ns=self._input_ns)
        self.silence = InputSilence(self, 'joint_states', 'cmd_vel', self.silence_s)
        self.create_service(Trigger, 'estimator/reset', self._on_reset)
        # the waits also end when no message comes at all (the end of a run)
        self.create_timer(0.1, self._on_wait_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0, self.silence.check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _build(self) -> None:
        sc = ros_parameters.scenario_of(self, TABLE.sections)
        self.scenario = sc
        self.estimator = Estimator(sc.estimator, sc.estimator_model())
        self.model_check = LiveCheck(model_armature(sc), torque_per_a(sc))  # the armature against the model
        warm_estimator(sc)  # load the compiled kernels now
        self.wish = EstimatorWish(sc)  # the closed loop's excitation wish on this estimator's state
        self.wish(self.estimator.state)  # its kernel loaded now too (the fresh state: no wish kept)
        self.wish.reset()
        # Estimates every publish period of stamp time (the first sample's included), and at the run's end.
        period_s = sc.sim.control_period_s
        self.js_period_ns = 1e9 * sc.joint_states_period_s()
        self.publish_ns = int(round(1e9 * messages.decimation(sc, sc.estimator.publish_rate_hz) * period_s))
        self.diag_ns = int(round(1e9 * messages.decimation(sc, self.diag_rate_hz) * period_s))
        self.end_ns = int(round(sc.sim.duration_s * 1e9))
        self.next_pub_ns: int | None = None
        self.next_diag_ns: int | None = None
        self.first_ns = 0
        self.count = 0

    def _on_params_set(self, params: list) -> None:
        if any(p.name.startswith('estimator.') for p in params):
            self._build()
            self.get_logger().info(f'estimator parameters changed: restarted in {self.scenario.estimator.mode} mode')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.estimator.reset()
        self.count = 0
        self.next_pub_ns = self.next_diag_ns = None
        response.success = True
        response.message = f'{self.scenario.estimator.mode} estimator restarted from the nominal robot'
        self.get_logger().info(response.message)
        return response

    def _read_ns(self) -> int:
        """The stamp of the input being read: the newest waiting joint_states sample, else the latest used (0
        before any)."""
        return self.pending[-1][0] if self.pending else self.last_stamp_ns

    def _input_ns(self) -> int:
        """The time of the input being read (`_read_ns`), else the clock. A cmd_vel stamp near it or near the
        clock is this graph's, so an estimator seconds behind its clock (/clock is read at depth 1) still
        pairs its backlog of cmd_vel by stamp."""
        return self._read_ns() or self.get_clock().now().nanoseconds

    def _on_wait_timer(self) -> None:
        self.free.begin()
        try:
            self._drain(force=False)
        finally:
            self.free.end()

    def _on_cmd_vel(self, t_ns: int | None, v: float, w: float) -> None:
        self.last_cmd_free_s = self.free.begin()
        try:
            self.silence.heard('cmd_vel')
            if not messages.finite(v, w):
                return
            if t_ns is None:  # timed by arrival: at the input being read, not at the clock's time, which a
                # node behind its graph reads ahead of its backlog (it would push out the stamped cmd_vel behind)
                self.arrival_timed += 1
                t_ns = self._read_ns()
            self.cmd.add(t_ns, v, w)
            self._drain(force=False)
        finally:
            self.free.end()

    def _on_voltage(self, raw: bytes) -> None:
        self.free.begin()
        try:
            values = self.volt_decoder.decode(raw)
            if values is None or len(values) < 2 or not messages.finite(values[0], values[1]):
                return
            self.volt[0] += values[0]
            self.volt[1] += values[1]
            self.volt[2] += 1
        finally:
            self.free.end()

    def _on_joint_states(self, raw: bytes) -> None:
        arrived_s = self.free.begin()
        try:
            self._take_joint_states(raw, arrived_s)
        finally:
            self.free.end()

    def _take_joint_states(self, raw: bytes, arrived_s: float) -> None:
        self.silence.heard('joint_states')
        if not self.guard.accept():
            return
        sample = self.js_decoder.decode(raw)
        if sample is None:  # no velocities
            return
        t_ns = sample[0] * 1_000_000_000 + sample[1]
        if not self.guard.accept_stamp(t_ns):
            return
        if self.prev_js_ns is not None:  # samples missing by the stamps, at the nominal rate
            self.js_missing += max(int((t_ns - self.prev_js_ns) / self.js_period_ns + 0.5) - 1, 0)
        else:
            self.first_js_ns = t_ns
        self.prev_js_ns = t_ns
        volts = tuple(self.volt)
        self.volt = [0.0, 0.0, 0]
        self.pending.append((t_ns, sample[2:], volts, arrived_s))
        self._drain(force=self.scenario.estimator.mode == 'paper')

    def _drain(self, force: bool) -> None:
        """Use the waiting samples whose cmd_vel came; leave out (count in reference_late) those that waited
        reference_wait_s while no cmd_vel came (since their arrival and since the latest cmd_vel), and the
        oldest beyond max_pending. `force` (paper mode, the end of a run) uses every sample, each with the
        latest cmd_vel at or before its stamp.

        A sample paired with an older cmd_vel than its own gives the robust estimator wrong instruments (the
        reference and its rate), so a backlog's samples wait for their cmd_vel, which comes behind them; one
        whose cmd_vel never comes is left out (a hole, which the estimator integrates across) and the estimate
        is still published at its stamp.
        The wait is free time (`nodes/free_time.py`): time in this node's own callbacks, or with its process
        stopped or off the CPU, is time it could not have read a cmd_vel, and does not count.
        """
        pending = self.pending
        if not pending:
            return
        newest = self.cmd.newest_ns
        est = self.estimator
        quiet_since = self.free.free_s - self.reference_wait_s  # no cmd_vel came after this (free seconds)
        while pending:
            t_ns, sample, volts, arrived_s = pending[0]
            unpaired = False
            if not (force or (newest is not None and newest >= t_ns)):
                if not (max(arrived_s, self.last_cmd_free_s) <= quiet_since or len(pending) > self.max_pending):
                    break
                unpaired = self.reference_wait_s > 0.0  # 0: outside commands, each used with the newest
            pending.popleft()
            if unpaired:  # left out: a hole does not bias the estimate, another stamp's reference does
                self.reference_late += 1
            else:
                ref = self.cmd.at(t_ns)
                v_ref, w_ref = (ref[1], ref[2]) if ref is not None else (0.0, 0.0)
                if volts[2]:
                    est.add_voltage(volts[0], volts[1], volts[2])
                effort = (sample[2], sample[3]) if messages.finite(sample[2], sample[3]) else (None, None)
                est.update(sample[0], sample[1], *effort, v_ref, w_ref, stamp_ns=t_ns)
                self.model_check.add(sample[0], sample[1], *effort, volts)
            self.last_stamp_ns = t_ns
            if self.next_pub_ns is None:
                self.next_pub_ns = self.next_diag_ns = self.first_ns = t_ns
            end = t_ns - self.first_ns >= self.end_ns
            if t_ns >= self.next_pub_ns or end:
                diag = t_ns >= self.next_diag_ns or end
                self.publish(t_ns, diagnostics=diag)
                while self.next_pub_ns <= t_ns:
                    self.next_pub_ns += self.publish_ns
                while diag and self.next_diag_ns <= t_ns:
                    self.next_diag_ns += self.diag_ns
            self.count += 1

    def flush(self) -> None:
        """Use every waiting sample now (end of a run)."""
        self._drain(force=True)

    def publish(self, t_ns: int, diagnostics: bool) -> None:
        """The estimate topics for the sample stamped t_ns."""
        est = self.estimator.estimate()
        self.last_estimate = est
        msg = InertiaStamped()
        messages.set_stamp(msg.header.stamp, t_ns)
        msg.header.frame_id = messages.BASE_FRAME
        msg.inertia.m = est.mass_kg
        msg.inertia.com.x = -est.d_m
        msg.inertia.izz = est.inertia_kg_m2
        self.pub_inertia.publish(msg)
        self.pub_mass.publish(Float64(data=est.payload_kg))
        err = TwistStamped()
        err.header.stamp = msg.header.stamp
        err.header.frame_id = messages.BASE_FRAME
        err.twist.linear.x, err.twist.angular.z = est.e_v, est.e_w
        self.pub_err.publish(err)
        if diagnostics:
            self.pub_diag.publish(self.diagnostic(est, t_ns))

    def diagnostic(self, est: Estimate, t_ns: int) -> DiagnosticArray:
        """DiagnosticArray with the same keys as the offline bags', plus the estimator's input."""
        sc = self.scenario
        sensors = sensor_report(sc.encoder, sc.joint_states, sc.estimator, sc.sim.control_period_s,
                                sc.robot.wheel_radius_m, measured_rate_hz=est.input_rate_hz,
                                measured_jitter_s=self.estimator.stamp_jitter_s, torque_source=est.torque_source)
        lost = self.lost.warning()
        missing = f'{self.js_missing} joint_states missing by their stamps' if self.js_missing else None
        warnings = (*est.warnings, *sensors['warnings'], *(w for w in (lost, missing) if w))
        stds = {name: getattr(est, name) for name in contract.HUGE_STD}
        huge = [n for n, v in stds.items() if not v == v or v > contract.HUGE_STD[n]]
        status = DiagnosticStatus(name=self.get_fully_qualified_name(),
                                  hardware_id=contract.hardware_id(self.get_namespace()))
        if est.excitation < 1.0 or huge or warnings:
            status.level = DiagnosticStatus.WARN
            reasons = (['low excitation'] if est.excitation < 1.0 else []) + [f'large {n}' for n in huge]
            reasons += [w for w in warnings if 'excite' not in w]
            status.message = ', '.join(reasons)
        else:
            status.level = DiagnosticStatus.OK
            status.message = f'payload {est.payload_kg:.3f} kg +- {1.96 * est.mass_std_kg:.3f} kg (95 %)'
        values = {
            'mode': est.mode, 'payload_kg': _fmt(est.payload_kg), 'mass_std_kg': _fmt(est.mass_std_kg),
            'd_m': _fmt(est.d_m), 'd_std_m': _fmt(est.d_std_m), 'inertia_kg_m2': _fmt(est.inertia_kg_m2),
            'inertia_std_kg_m2': _fmt(est.inertia_std_kg_m2),
            'inertia_with_d_kg_m2': _fmt(est.inertia_with_d_kg_m2), 'excitation': _fmt(est.excitation),
            'changes_detected': str(est.changes), 'robot_mass_kg': _fmt(est.mass_kg - est.payload_kg),
            'candidate': str(int(est.candidate)), 'mass_drift_share': _fmt(est.mass_drift_share),
            'inertia_drift_share': _fmt(est.inertia_drift_share),
            WANTS_KEY: str(int(self.wish(self.estimator.state))),
            'samples': str(est.samples), 'rejected': str(est.rejected),
            'velocity_method': sensors['velocity_method'], 'input_rate_hz': _fmt(sensors['input_rate_hz']),
            'stamp_jitter_s': _fmt(self.estimator.stamp_jitter_s), 'torque_source': sensors['torque_source'],
            'warnings': '; '.join(warnings),
            'namespace': self.get_namespace(),
            **{f'lost_{topic}': str(n) for topic, n in self.lost.counts.items()},
            'cmd_vel_timed_by_arrival': str(self.arrival_timed),
            'reference_late': str(self.reference_late),
            'joint_states_missing': str(self.js_missing),
            'joint_states_first_stamp_ns': str(self.first_js_ns if self.first_js_ns is not None else -1),
            'joint_states_silences': str(self.silence.silences),
        }
        check, checked = self.model_check.diagnostic_values(est.mass_kg, est.mass_std_kg, est.inertia_kg_m2,
                                                            est.inertia_std_kg_m2)
        values.update(checked)  # model_mismatch_flagged, model_mismatch, stds widened by a flagged misfit
        if check.flagged:
            warned = status.level == DiagnosticStatus.WARN
            status.level = DiagnosticStatus.WARN
            status.message = check.message + (f', {status.message}' if warned else '')
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        messages.set_stamp(msg.header.stamp, t_ns)
        return msg


def main(args: list[str] | None = None) -> None:
    """Console script `estimator_node`."""
    process.run_node(EstimatorNode, args)


if __name__ == '__main__':
    main()
