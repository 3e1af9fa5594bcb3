"""estimator_node: the core payload / inertia estimator, one update per joint_states sample.

Subscribes joint_states and cmd_vel (the reference the robust mode needs; each joint_states sample is
paired with the cmd_vel of its stamp). Publishes estimator/inertia (m, com.x = -d, izz = J_t),
estimator/payload_mass, estimator/prediction_error (e_v in linear.x, e_w in angular.z) every
1/estimator.publish_rate_hz of samples and /diagnostics once a second. Service estimator/reset.
"""

from __future__ import annotations

import collections

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import InertiaStamped, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from evarobot_lowlevel.bag import contract
from evarobot_lowlevel.estimation.estimator import Estimate, Estimator
from evarobot_lowlevel.nodes import common, wire
from evarobot_lowlevel.nodes.guard import JointStatesGuard
from evarobot_lowlevel.nodes.controller_node import CmdVelBuffer, cmd_vel_subscription


def _fmt(value: float) -> str:
    return f'{float(value):.9g}'


class EstimatorNode(Node):
    """Payload, inertia and CoM estimator of the Evarobot."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters and start from the nominal robot."""
        super().__init__('estimator', **kwargs)
        self.stamped = common.declare(self, 'use_stamped_cmd_vel', True, 'cmd_vel is TwistStamped (else Twist)')
        self.max_pending = common.declare(self, 'max_pending', 200, 'samples waiting for their cmd_vel '
                                          'before they are used with the latest one', low=1, high=100000)
        self.diag_rate_hz = common.declare(self, 'diagnostics_rate_hz', 1.0, '/diagnostics rate (samples)',
                                           low=0.01, high=100.0)
        common.declare_sections(self, common.ESTIMATOR_SECTIONS, runtime=('estimator.',))
        self.add_on_set_parameters_callback(common.validator(self, common.ESTIMATOR_SECTIONS,
                                                             runtime=('estimator.',)))
        self.add_post_set_parameters_callback(self._on_params_set)
        self._build()
        self.cmd = CmdVelBuffer()
        self.pending: collections.deque[tuple[int, tuple[float, float, float, float]]] = collections.deque()
        self.last_estimate: Estimate | None = None
        self.last_stamp_ns = 0

        self.pub_inertia = self.create_publisher(InertiaStamped, 'estimator/inertia', common.SLOW_QOS)
        self.pub_mass = self.create_publisher(Float64, 'estimator/payload_mass', common.SLOW_QOS)
        self.pub_err = self.create_publisher(TwistStamped, 'estimator/prediction_error', common.SLOW_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', common.SLOW_QOS)
        self.guard = JointStatesGuard(self)  # one trusted publisher, increasing stamps
        self.js_decoder = wire.joint_state_decoder(common.JOINT_NAMES)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, common.STEP_QOS, raw=True)
        cmd_vel_subscription(self, self.stamped, self._on_cmd_vel)
        self.create_service(Trigger, 'estimator/reset', self._on_reset)

    def _build(self) -> None:
        sc = common.scenario_of(self, common.ESTIMATOR_SECTIONS)
        self.scenario = sc
        self.estimator = Estimator(sc.estimator, sc.estimator_model())
        warm = Estimator(sc.estimator, sc.estimator_model())  # load the compiled kernels now
        warm.update(1.0, 1.0, 0.1, 0.1, 1.0, 0.0)
        warm.estimate()
        self.publish_every = common.decimation(sc, sc.estimator.publish_rate_hz)
        self.last_count = int(round(sc.sim.duration_s / sc.sim.control_period_s))  # sample of the run's end
        self.diag_every = common.decimation(sc, self.diag_rate_hz)
        self.count = 0

    def _on_params_set(self, params: list) -> None:
        if any(p.name.startswith('estimator.') for p in params):
            self._build()
            self.get_logger().info(f'estimator parameters changed: restarted in {self.scenario.estimator.mode} mode')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.estimator.reset()
        self.count = 0
        response.success = True
        response.message = f'{self.scenario.estimator.mode} estimator restarted from the nominal robot'
        self.get_logger().info(response.message)
        return response

    def _on_cmd_vel(self, t_ns: int | None, v: float, w: float) -> None:
        if not common.finite(v, w):
            return
        if t_ns is None:
            t_ns = self.get_clock().now().nanoseconds
        self.cmd.add(t_ns, v, w)
        self._drain(force=False)

    def _on_joint_states(self, raw: bytes) -> None:
        if not self.guard.accept():
            return
        sample = self.js_decoder.decode(raw)
        if sample is None or not common.finite(sample[4], sample[5]):  # no velocities or no efforts
            return
        t_ns = sample[0] * 1_000_000_000 + sample[1]
        if not self.guard.accept_stamp(t_ns):
            return
        self.pending.append((t_ns, sample[2:]))
        self._drain(force=self.scenario.estimator.mode == 'paper')

    def _drain(self, force: bool) -> None:
        pending = self.pending
        newest = self.cmd.newest_ns
        while pending:
            t_ns, sample = pending[0]
            if not (force or len(pending) > self.max_pending or (newest is not None and newest >= t_ns)):
                break
            pending.popleft()
            ref = self.cmd.at(t_ns)
            v_ref, w_ref = (ref[1], ref[2]) if ref is not None else (0.0, 0.0)
            self.estimator.update(sample[0], sample[1], sample[2], sample[3], v_ref, w_ref)
            self.last_stamp_ns = t_ns
            if self.count % self.publish_every == 0 or self.count == self.last_count:
                self.publish(t_ns, diagnostics=self.count % self.diag_every == 0 or self.count == self.last_count)
            self.count += 1

    def flush(self) -> None:
        """Use every waiting sample now (end of a run)."""
        self._drain(force=True)

    def publish(self, t_ns: int, diagnostics: bool) -> None:
        """The estimate topics for the sample stamped t_ns."""
        est = self.estimator.estimate()
        self.last_estimate = est
        msg = InertiaStamped()
        common.set_stamp(msg.header.stamp, t_ns)
        msg.header.frame_id = common.BASE_FRAME
        msg.inertia.m = est.mass_kg
        msg.inertia.com.x = -est.d_m
        msg.inertia.izz = est.inertia_kg_m2
        self.pub_inertia.publish(msg)
        self.pub_mass.publish(Float64(data=est.payload_kg))
        err = TwistStamped()
        err.header.stamp = msg.header.stamp
        err.header.frame_id = common.BASE_FRAME
        err.twist.linear.x, err.twist.angular.z = est.e_v, est.e_w
        self.pub_err.publish(err)
        if diagnostics:
            self.pub_diag.publish(self.diagnostic(est, t_ns))

    def diagnostic(self, est: Estimate, t_ns: int) -> DiagnosticArray:
        """DiagnosticArray with the same keys as the offline bags'."""
        stds = {name: getattr(est, name) for name in contract.HUGE_STD}
        huge = [n for n, v in stds.items() if not v == v or v > contract.HUGE_STD[n]]
        status = DiagnosticStatus(name=contract.DIAGNOSTIC_NAME, hardware_id=contract.HARDWARE_ID)
        if est.excitation < 1.0 or huge or est.warnings:
            status.level = DiagnosticStatus.WARN
            reasons = (['low excitation'] if est.excitation < 1.0 else []) + [f'large {n}' for n in huge]
            reasons += [w for w in est.warnings if 'excite' not in w]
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
            'samples': str(est.samples), 'rejected': str(est.rejected), 'warnings': '; '.join(est.warnings),
            'namespace': self.get_namespace(),
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        common.set_stamp(msg.header.stamp, t_ns)
        return msg


def main(args: list[str] | None = None) -> None:
    """Console script `estimator_node`."""
    common.run_node(EstimatorNode, args)


if __name__ == '__main__':
    main()
