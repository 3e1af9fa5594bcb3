"""plant_node: the simulated Evarobot (core `Plant`), stepping in sim time like a ROS simulator.

Modes (parameter `mode`, fixed at start):
* lockstep: one step per command of the current step, as fast as the graph answers;
* realtime: the same lockstep, paced to the wall clock: step k is published no earlier than
  k * control_period_s / real_time_factor after the start (as Gazebo's real-time factor). Results are
  those of lockstep, step for step; a graph too slow for the factor runs slower and counts late steps;
* async: free-running on a wall-clock timer, stamps on the system clock, whatever command arrived in
  time (late steps and command latency counted): for studying jitter, not reproducible.

Subscribes wheel_voltage_cmd; publishes /clock (lockstep, realtime), joint_states, wheel_voltage, odom,
ground_truth (50 Hz), /tf beside odom where tf2_msgs is importable (nodes/live_tf.py),
plant/true_inertia (transient local) and /diagnostics (1 Hz of wall time) with
the steps, late steps, command latency (async) and the real-time factor achieved.

joint_states come at joint_states.rate_hz (sample j at step round(j T / h)) with stamp noise
joint_states.stamp_jitter_s and, with joint_states.effort false, an empty effort; when they are not the
every-step measurement, that goes to driver/joint_states for the PI (controller_node).
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import InertiaStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from evarobot_lowlevel.interfaces import contract
from evarobot_lowlevel.interfaces.odom_covariance import OdomNoise
from evarobot_lowlevel.model import kernels as mk
from evarobot_lowlevel.model.odometry import OD_X, OD_Y, OD_YAW, odometry_state, odometry_update
from evarobot_lowlevel.model.params import payload_changes
from evarobot_lowlevel.model.plant import Plant
from evarobot_lowlevel.description.urdf import robot_urdf
from evarobot_lowlevel.nodes import messages, process, ros_parameters, wire
from evarobot_lowlevel.nodes.qos import CLOCK_QOS, LATCHED_QOS, SLOW_QOS, STEP_QOS
from evarobot_lowlevel.nodes.command_guard import CommandGuard
from evarobot_lowlevel.nodes.live_tf import LiveTf
from evarobot_lowlevel.nodes.parameter_table import NODES, PLANT
from evarobot_lowlevel.nodes.plant_joint_states import JointStatesOut
from evarobot_lowlevel.nodes.plant_timing import StepTiming
from evarobot_lowlevel.nodes.warm import plant_start_state, start_reference, warm_plant

OWN_TICK_S = 0.01  # while a stranger publishes, the plant steps on its own this often (the steps due)
OWN_MAX_STEPS = 10  # ... at most this many per tick
START_SETTLE_NS = 250_000_000  # the subscriber count holds this long (steady time) before step 0
TABLE = NODES['plant']  # parameters: node-local, core sections, which core names may change while running


class PlantNode(Node):
    """Steps the core plant once per command (lockstep, realtime) or per wall-clock period (async)."""

    def __init__(self, **kwargs) -> None:
        """Declare parameters, build the plant at the trajectory's start and wait for `start()`."""
        super().__init__('plant', **kwargs)
        self.mode = ros_parameters.declare(self, PLANT['mode'])
        self.rtf = ros_parameters.declare(self, PLANT['real_time_factor'])
        self.command_timeout_s = ros_parameters.declare(self, PLANT['command_timeout_s'])
        self.lockstep_timeout_s = ros_parameters.declare(self, PLANT['lockstep_timeout_s'])
        self.odom_rate_hz = ros_parameters.declare(self, PLANT['odom_rate_hz'])
        self.wait_for_subscribers = ros_parameters.declare(self, PLANT['wait_for_subscribers'])
        self.clock_every = ros_parameters.declare(self, PLANT['clock_every_steps'])
        self.publish_clock = ros_parameters.declare(self, PLANT['publish_clock'])
        self.autostart = ros_parameters.declare(self, PLANT['autostart'])
        self.stop_at_end = ros_parameters.declare(self, PLANT['stop_at_end'])
        self.at_end = ros_parameters.declare(self, PLANT['at_end'])
        self.exit_requested = False  # at_end exit: run_node ends the process after this spin
        ros_parameters.declare_sections(self, TABLE.sections, runtime=TABLE.runtime)
        self.scenario = ros_parameters.scenario_of(self, TABLE.sections)
        self.add_on_set_parameters_callback(
            ros_parameters.validator(self, TABLE.sections, runtime=TABLE.runtime))
        self.add_post_set_parameters_callback(self._on_params_set)

        sc = self.scenario
        reference = start_reference(sc)
        x0, y0, yaw0 = reference[:3]
        params = sc.plant()
        self.plant = Plant(params, plant_start_state(sc, reference))
        self._schedule = self._payload_schedule()
        warm_plant(params, self.plant.state)  # load the compiled kernels now, not at step 0
        self.period_ns = messages.period_ns(sc)
        self.total_steps = int(round(sc.sim.duration_s / sc.sim.control_period_s))
        self.odom_every = messages.decimation(sc, self.odom_rate_hz)
        self.r, self.sep = sc.robot.wheel_radius_m, sc.robot.wheel_separation_m
        self.k_l, self.k_r = sc.robot.left_wheel_radius_multiplier, sc.robot.right_wheel_radius_multiplier
        self.odom = odometry_state(x0, y0, yaw0, self.plant.meas[mk.MEAS_POS_L], self.plant.meas[mk.MEAS_POS_R])
        self.odom_vw = (0.0, 0.0)
        prefix = contract.frame_prefix(self.get_namespace())  # odom and ground_truth frames, as /tf has them
        self.odom_frames = (prefix + messages.ODOM_FRAME, prefix + messages.BASE_FRAME)
        self.odom_noise = OdomNoise.from_flat(sc.to_flat(), self.odom_every * sc.sim.control_period_s)

        self.held = (0.0, 0.0)  # last command [left, right] V
        self.last_cmd_step = 0  # plant step of the last command received
        self.have_cmd = False
        self.started = False
        self.finished = False
        self.stamp_ns = 0
        self.t0_ns = 0
        self.timeouts = 0
        self.zeroed_steps = 0
        self.timeout_hold_s = math.nan  # plant time the last command was held before the latest 0 V timeout
        self._zeroing = False
        self.stale = 0
        self.spurious = 0
        self._last_advance = 0.0
        self.peak_v = 0.0
        self.timing = StepTiming(self.period_ns, self.rtf)
        self.on_finished = None  # optional callable, set by `evarobot run`
        self.step_hook = None  # optional callable(step, state) after each step, set by `evarobot run`

        sim_time = self.mode != 'async'
        self.pub_clock = (self.create_publisher(ClockMsg, '/clock', CLOCK_QOS)
                          if sim_time and self.publish_clock else None)
        if self.pub_clock is not None and self.clock_every < 10:  # a slow setting chosen: said once
            self.get_logger().info(f'clock_every_steps {self.clock_every}: /clock this often is slower than the '
                                   'default 10 (the nodes compute on the message stamps)')
        self.pub_js = self.create_publisher(JointState, 'joint_states', STEP_QOS)
        self.pub_driver = (None if messages.joint_states_every_step(sc) else
                           self.create_publisher(JointState, messages.DRIVER_TOPIC, STEP_QOS))
        self.js_out = JointStatesOut(sc, self.total_steps, self.pub_js, self.pub_driver)
        self.pub_volt = self.create_publisher(Float64MultiArray, 'wheel_voltage', STEP_QOS)
        self._publish_volt = wire.raw_publisher(self.pub_volt)
        self.pub_odom = self.create_publisher(Odometry, 'odom', SLOW_QOS)
        self.pub_gt = self.create_publisher(Odometry, 'ground_truth', SLOW_QOS)
        self.pub_inertia = self.create_publisher(InertiaStamped, 'plant/true_inertia', LATCHED_QOS)
        # The robot's URDF (model/urdf.py), as robot_state_publisher offers it: transient local.
        self.pub_description = self.create_publisher(String, 'robot_description', LATCHED_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', SLOW_QOS)
        # /tf beside /odom where tf2_msgs is importable, wheels placed as the URDF has them (nodes/live_tf.py)
        self.live_tf = LiveTf(self, prefix, params.robot.wheel_separation_m, params.robot.wheel_radius_m)
        self.guard = CommandGuard(self, params.motor.supply_voltage_v, self._on_strangers)
        self.create_subscription(Float64MultiArray, 'wheel_voltage_cmd', self._on_cmd, STEP_QOS, raw=True)

        # Every-step messages serialized in place (nodes/wire.py); /clock reused.
        self.volt_encoder = wire.multi_array_encoder('wheel', 2)
        self.clock_msg = ClockMsg()

        self.create_service(Trigger, 'plant/start', self._on_start)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.watchdog = None
        self.own_timer = None  # lockstep, realtime: steps while a stranger publishes (nodes/command_guard.py)
        self.step_timer = None
        self.diag_timer = None
        self.start_timer = None
        self._wait_said = False
        self._matched_ns: int | None = None  # steady time the subscriber count first reached its target
        if self.autostart:
            self.start_timer = self.create_timer(0.05, self._try_start, clock=self.steady)

    # ---- start / stop -------------------------------------------------------------------------------
    def _try_start(self) -> None:
        if self.started:
            return
        count = self.pub_js.get_subscription_count()
        if self.pub_driver is not None:
            count += self.pub_driver.get_subscription_count()
        if count < self.wait_for_subscribers:
            self._matched_ns = None
        elif self.wait_for_subscribers == 0:
            self.start()
            return
        else:
            # The plant's writers match a reader before that reader matches them, and a volatile reader drops
            # what comes in between: the count must hold for START_SETTLE_NS, or step 0 can miss a recorder.
            now_ns = self.steady.now().nanoseconds
            if self._matched_ns is None:
                self._matched_ns = now_ns
            if now_ns - self._matched_ns >= START_SETTLE_NS:
                self.start()
            return
        if not self._wait_said:
            self._wait_said = True
            self.get_logger().info(f'waiting for {self.wait_for_subscribers} subscribers of joint_states '
                                   f'(the controller, the estimator, ...; {count} so far) before step 0 '
                                   '(wait_for_subscribers; 0: start at once)')

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        already = self.started
        self.start()
        response.success = True
        response.message = 'already running' if already else f'started in {self.mode} mode'
        return response

    def start(self) -> None:
        """Publish step 0 and start stepping."""
        if self.started:
            return
        self.started = True
        if self.start_timer is not None:
            self.start_timer.cancel()
        if self.mode == 'async':
            self.t0_ns = self.get_clock().now().nanoseconds
        self.timing.start(free_running=self.mode == 'async')
        self.stamp_ns = self.t0_ns
        self.publish_inertia()
        self.publish_step()
        self._last_advance = time.monotonic()
        if self.mode != 'async':
            self.watchdog = self.create_timer(self.lockstep_timeout_s, self._on_watchdog, clock=self.steady)
            # Always running (cancelled and reset from another timer's callback under the EventsExecutor it
            # stayed silent, see advance): it does nothing unless a stranger is there.
            self.own_timer = self.create_timer(OWN_TICK_S, self._on_own_step, clock=self.steady)
        else:
            self.step_timer = self.create_timer(self.scenario.sim.control_period_s, self._on_tick,
                                                clock=self.steady)
        self.diag_timer = self.create_timer(1.0, self.publish_diagnostics, clock=self.steady)
        self.get_logger().info(f'started in {self.mode} mode, {self.total_steps} steps, payload '
                               f'{self.plant.params.payload.mass_kg:g} kg')

    def stop(self) -> None:
        """Stop stepping (end of the run)."""
        self.finished = True
        self.timing.finish()
        for timer in (self.watchdog, self.own_timer, self.step_timer, self.diag_timer):
            if timer is not None:
                timer.cancel()
        self.publish_diagnostics()  # the final one: finished = true, with the run's totals
        if self.plant.step_index >= self.total_steps:
            self._log_end()
        if self.on_finished is not None:
            self.on_finished()

    def _log_end(self) -> None:
        """The scenario's end, what the node does now (at_end), and the run's figures."""
        steps = self.plant.step_index
        what = ('exiting (at_end: exit)' if self.at_end == 'exit' else
                'holding: /clock stopped, the final /diagnostics sent; Ctrl-C ends it (at_end: hold)')
        self.get_logger().info(f'scenario finished: {steps} steps, {steps * self.period_ns * 1e-9:g} s of plant '
                               f'time, {self.timeouts} command timeouts, achieved real-time factor '
                               f'{self.achieved_rtf():.3g}; {what}')
        self.exit_requested = self.at_end == 'exit'

    # ---- parameters -----------------------------------------------------------------------------------
    def _payload_schedule(self) -> list[tuple[int, float]]:
        """payload.changes as (step, kg), from the current step on."""
        period = self.scenario.sim.control_period_s
        steps = [(int(round(t_s / period)), kg) for t_s, kg in payload_changes(self.scenario.payload.changes)]
        return [(k, kg) for k, kg in steps if k >= self.plant.step_index]

    def _apply_schedule(self) -> None:
        """A scheduled change is due: set payload.mass_kg (parameter service semantics, truth published)."""
        kg = None
        while self._schedule and self._schedule[0][0] <= self.plant.step_index:
            kg = self._schedule.pop(0)[1]
        if kg is not None:
            self.set_parameters([Parameter('payload.mass_kg', value=float(kg))])

    def _on_params_set(self, params: list) -> None:
        if any(p.name == 'payload.changes' for p in params):
            self.scenario = ros_parameters.scenario_of(self, TABLE.sections)
            self._schedule = self._payload_schedule()
        if any(p.name.startswith('payload.') and p.name != 'payload.changes' for p in params):
            self.scenario = ros_parameters.scenario_of(self, TABLE.sections)
            self.plant.set_payload(self.scenario.payload)
            self.publish_inertia()
            self.get_logger().info(f'payload changed to {self.scenario.payload.mass_kg:g} kg at '
                                   f'x = {self.scenario.payload.com_x_m:g} m')

    def publish_inertia(self) -> None:
        """plant/true_inertia: m, com.x = x_G, izz = J_t about P; robot_description with the payload."""
        params = self.plant.params
        self.pub_description.publish(String(data=robot_urdf(params.robot, params.payload, messages.JOINT_NAMES)))
        props = self.plant.params.mass_properties()
        msg = InertiaStamped()
        messages.set_stamp(msg.header.stamp, self.stamp_ns)
        msg.header.frame_id = messages.BASE_FRAME
        msg.inertia.m = props.mass_kg
        msg.inertia.com.x = props.com_x_m
        msg.inertia.izz = props.inertia_p_kg_m2
        self.pub_inertia.publish(msg)

    # ---- commands -------------------------------------------------------------------------------------
    def _on_cmd(self, raw: bytes) -> None:
        command = self.guard.check(raw)  # None: malformed, beyond the supply or while a stranger publishes
        if command is None or not self.started or self.finished:
            return
        left, right, stamp = command
        if self.mode != 'async':
            if stamp != self.stamp_ns:
                self.stale += 1  # a late answer to a step already taken
                return
            self.held = (left, right)
            self.have_cmd = True
            self.last_cmd_step = self.plant.step_index
            self.advance()
        else:
            self.held = (left, right)
            self.have_cmd = True
            self.last_cmd_step = self.plant.step_index
            self.timing.answered(self.plant.step_index, stamp, self.t0_ns)

    def _on_strangers(self, crowded: bool) -> None:
        """A stranger came or went (nodes/command_guard.py): 0 V at once (the plant then steps on its own)."""
        if crowded:
            self.have_cmd = False

    def _on_own_step(self) -> None:
        """While a stranger publishes (the controller ignores joint_states then): the steps due, at 0 V.

        Due: realtime, those whose wall-clock time has come; lockstep, one per control period of wall time
        (OWN_TICK_S / control_period_s per tick). At most OWN_MAX_STEPS per tick.
        """
        if self.finished or not self.guard.stepping():
            return
        if self.guard.crowded:
            self.have_cmd = False
        if self.mode == 'realtime':
            due = int((time.monotonic_ns() - self.timing.pace_t0_ns) / self.timing.pace_period_ns)
        else:
            due = self.plant.step_index + int(round(OWN_TICK_S / self.scenario.sim.control_period_s))
        due = min(due, self.plant.step_index + OWN_MAX_STEPS)
        while self.plant.step_index < due and not self.finished:
            self.advance(reset_watchdog=False)

    def _on_watchdog(self) -> None:
        if self.finished:
            return
        if time.monotonic() - self._last_advance < self.lockstep_timeout_s:
            self.spurious += 1  # a timer event dispatched just before its reset (EventsExecutor): not late
            return
        self.timeouts += 1
        self.get_logger().warning('no wheel_voltage_cmd for the current step: stepping with the held command',
                                  throttle_duration_sec=1.0)
        self.advance()

    # Wall-clock figures (nodes/plant_timing.py), under the names `evarobot run` reports.
    @property
    def late_steps(self) -> int:
        """Steps taken more than one (wall) period after their time."""
        return self.timing.late_steps

    @property
    def max_lag_ns(self) -> int:
        """Largest lag of a step behind its wall-clock time."""
        return self.timing.max_lag_ns

    @property
    def js_published(self) -> int:
        """joint_states messages sent."""
        return self.js_out.published

    @property
    def js_last_stamp_ns(self) -> int:
        """Stamp of the last joint_states sent."""
        return self.js_out.last_stamp_ns

    def latency_stats(self) -> tuple[float, float]:
        """Command latency p50 and p99 in seconds (async; NaN without samples)."""
        return self.timing.latency_stats()

    def achieved_rtf(self) -> float:
        """Plant time over wall time since the start (to the end once finished); NaN before the start."""
        return self.timing.achieved_rtf(self.plant.step_index * self.scenario.sim.control_period_s, self.finished)

    def _on_tick(self) -> None:
        """Async: take every step whose wall-clock time has come (missed ones with the held command).

        Step k+1 is due at t0 + (k+1) * period; the step index follows wall time, not the number of timer
        events, so plant time never falls behind. A step taken more than one period after it was due
        (a missed timer slot) counts as late.
        """
        now = time.monotonic_ns()
        due = self.timing.due_step(now)
        while self.plant.step_index < due and not self.finished:
            self.timing.take_step(self.plant.step_index, now)
            self.advance()

    def command(self) -> tuple[float, float]:
        """The voltages for this step: the held command, or 0 V when it is older than command_timeout_s."""
        age_s = (self.plant.step_index - self.last_cmd_step) * self.scenario.sim.control_period_s
        if not self.have_cmd or age_s > self.command_timeout_s + 1e-12:
            if self.have_cmd:
                if not self._zeroing:
                    self._zeroing = True
                    self.timeout_hold_s = age_s - self.scenario.sim.control_period_s
                self.get_logger().warning(f'no wheel_voltage_cmd for {age_s:.3f} s: 0 V',
                                          throttle_duration_sec=1.0)
            self.zeroed_steps += 1
            return 0.0, 0.0
        self._zeroing = False
        return self.held

    # ---- stepping -------------------------------------------------------------------------------------
    def advance(self, reset_watchdog: bool = True) -> None:
        """Integrate one period with the current command and publish the new step.

        `reset_watchdog` false from another timer's callback: a timer reset from another timer's callback
        under the EventsExecutor was seen to leave both silent; without the reset the watchdog finds the
        step recent and does nothing.
        """
        if self.finished:
            return
        if self._schedule and self._schedule[0][0] <= self.plant.step_index:
            self._apply_schedule()
        left, right = self.command()
        if self.mode == 'realtime':
            self.timing.pace(self.plant.step_index)
        applied = self.plant.step(left, right)
        self.peak_v = max(self.peak_v, abs(applied[0]), abs(applied[1]))
        self._publish_volt(self.volt_encoder.encode(applied[0], applied[1]))
        self.stamp_ns = self.t0_ns + self.plant.step_index * self.period_ns
        self.publish_step()
        self._last_advance = time.monotonic()
        if self.stop_at_end and self.plant.step_index >= self.total_steps:
            self.stop()
        elif self.watchdog is not None and reset_watchdog:
            self.watchdog.reset()

    def _update_odom(self) -> None:
        meas = self.plant.meas
        odometry_update(self.odom, meas[mk.MEAS_POS_L], meas[mk.MEAS_POS_R], self.r, self.sep, self.k_l, self.k_r)
        vel_l, vel_r = self.k_l * meas[mk.MEAS_VEL_L], self.k_r * meas[mk.MEAS_VEL_R]
        self.odom_vw = (0.5 * self.r * (vel_r + vel_l), self.r * (vel_r - vel_l) / self.sep)

    def publish_step(self) -> None:
        """/clock, joint_states, and every odom_every steps odom and ground_truth, for the current step."""
        stamp_ns = self.stamp_ns
        if self.pub_clock is not None and self.plant.step_index % self.clock_every == 0:
            messages.set_stamp(self.clock_msg.clock, stamp_ns)
            self.pub_clock.publish(self.clock_msg)
        self.js_out.publish(self.plant.step_index, self.plant.meas.tolist(), stamp_ns)
        self.timing.sent(self.plant.step_index)
        if self.step_hook is not None:
            self.step_hook(self.plant.step_index, self.plant.state)
        self._update_odom()
        if self.plant.step_index % self.odom_every == 0:
            st = self.plant.state
            self.pub_gt.publish(self._odometry(stamp_ns, st[0], st[1], st[2], st[3], st[4]))
            o = self.odom
            odom = self._odometry(stamp_ns, o[OD_X], o[OD_Y], o[OD_YAW], *self.odom_vw)
            wheels = (self.plant.meas[mk.MEAS_POS_L], self.plant.meas[mk.MEAS_POS_R])
            pose_cov, twist_cov = self.odom_noise.covariances(*self.odom_vw, wheels)
            odom.pose.covariance, odom.twist.covariance = pose_cov[0], twist_cov[0]
            self.pub_odom.publish(odom)
            self.live_tf.publish(stamp_ns, o[OD_X], o[OD_Y], o[OD_YAW], *wheels)

    def _odometry(self, stamp_ns: int, x: float, y: float, yaw: float, v: float, w: float) -> Odometry:
        msg = Odometry()
        messages.set_stamp(msg.header.stamp, stamp_ns)
        msg.header.frame_id, msg.child_frame_id = self.odom_frames
        msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
        messages.yaw_quaternion(msg.pose.pose.orientation, float(yaw))
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)
        return msg

    def publish_diagnostics(self) -> None:
        """/diagnostics: late steps, command latency p50/p99 (async), real-time factor, timeouts, final pose."""
        p50, p99 = self.latency_stats()
        steps = max(1, self.plant.step_index)
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=self.get_fully_qualified_name(),
                                  hardware_id=contract.hardware_id(self.get_namespace()),
                                  message=f'{self.mode}: {self.late_steps} late steps of {steps}')
        if self.late_steps / steps > 0.005:
            status.level = DiagnosticStatus.WARN
        values = {
            'mode': self.mode, 'namespace': self.get_namespace(), 'finished': str(self.finished).lower(),
            'steps': str(self.plant.step_index), 'late_steps': str(self.late_steps),
            'late_share': f'{self.late_steps / steps:.6f}', 'command_latency_p50_s': f'{p50:.6g}',
            'command_latency_p99_s': f'{p99:.6g}', 'commands': str(len(self.timing.latencies_ns)),
            'max_step_lag_s': f'{self.max_lag_ns * 1e-9:.6g}', 'zero_voltage_steps': str(self.zeroed_steps),
            'timeout_hold_s': f'{self.timeout_hold_s:.6g}', 'timeouts': str(self.timeouts),
            'stale_commands': str(self.stale), 'peak_voltage_v': f'{self.peak_v:.9g}',
            'pose': ','.join(f'{float(v):.9g}' for v in self.plant.state[:3]),
            'true_payload_kg': f'{self.plant.params.payload.mass_kg:.9g}',
            'true_mass_kg': f'{self.plant.params.mass_properties().mass_kg:.9g}',
            'real_time_factor': f'{self.rtf:.9g}' if self.mode == 'realtime' else 'nan',
            'achieved_real_time_factor': f'{self.achieved_rtf():.6g}',
            **self.guard.values(),
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg = DiagnosticArray(status=[status])
        messages.set_stamp(msg.header.stamp, self.stamp_ns)
        self.pub_diag.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Console script `plant_node`."""
    process.run_node(PlantNode, args)


if __name__ == '__main__':
    main()
