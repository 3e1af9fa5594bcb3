"""`evarobot run`: the live ROS 2 graph (plant, controller, estimator, trajectory, recorder) for one scenario.

Default: all five nodes in this process on one executor (EventsExecutor; measured fastest, see
bench/bench_graph.py: ~6 800 lockstep steps/s here against ~1 300 for one process per node). Time is
the plant's sim time on /clock, every node on use_sim_time:
* lockstep (default): as fast as the graph answers;
* realtime: the same steps paced to the wall clock at --real-time-factor (1.0 = real time, as Gazebo);
  results equal lockstep's;
* async: the plant free-runs on a wall-clock timer (stamps on the system clock): for jitter studies.
`--trajectory none` starts the robot at rest with no trajectory node: it follows cmd_vel (TwistStamped)
and cmd_vel_unstamped (Twist) from outside, e.g. a teleop. `--processes separate` starts one process per
node (commands/run_separate.py). Ctrl-C or SIGTERM stops everything and leaves a complete bag.
"""

from __future__ import annotations

import argparse
import gc
import math
import re
import time
from typing import Any

from evarobot_lowlevel.commands.common import (add_output_arguments, add_scenario_arguments, add_split_arguments,
                                               check_outputs, check_split, scenario_from_args,
                                               write_json)
from evarobot_lowlevel.commands.paths import replacing
from evarobot_lowlevel.commands.run_setup import (ESTIMATE_WAIT_S, NODE_NAMES, Tracker, bag_folder, bag_of,
                                                  node_parameters, run_result, wants_trajectory)
from evarobot_lowlevel.commands.graph_check import own_names, refuse_other_graph, sole_topics
from evarobot_lowlevel.errors import EvarobotError, ParameterError
from evarobot_lowlevel.first_run import compile_notice
from evarobot_lowlevel.nodes.parameter_table import PLANT_MODES
from evarobot_lowlevel.nodes.warm import warm_kernels
from evarobot_lowlevel.sim.params import Scenario

NAMESPACE_RE = re.compile(r'[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*')


def _factor(text: str) -> float:
    value = float(text)
    if not 0.001 <= value <= 1000.0:  # also rejects NaN
        raise argparse.ArgumentTypeError(f'{text}: must be in [0.001, 1000]')
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `evarobot run`."""
    add_scenario_arguments(parser)  # --payload, --duration, --seed, ..., --params, --set (shared with sim)
    add_output_arguments(parser)  # --bag, --storage, --json [FILE] (shared with sim)
    add_split_arguments(parser)  # --max-bag-duration, --max-bag-size (shared with sim)
    parser.add_argument('--mode', choices=PLANT_MODES, default='lockstep',
                        help='lockstep: as fast as the graph allows, in sim time; realtime: lockstep paced to the '
                        'wall clock at --real-time-factor; async: free-running on the wall clock (jitter studies)')
    parser.add_argument('--real-time-factor', type=_factor, default=1.0, metavar='F',
                        help='realtime: sim seconds per wall second (default 1.0)')
    parser.add_argument('--namespace', metavar='NS', action='append',
                        help='robot namespace (repeat for several robots on one domain)')
    parser.add_argument('--robot-payload', metavar='KG', type=float, action='append',
                        help='payload of each robot, in --namespace order (repeat; default --payload for all)')
    parser.add_argument('--processes', choices=('one', 'separate'), default='one',
                        help='one process with one executor (default, faster) or one process per node')
    parser.add_argument('--executor', choices=('events', 'single'), default='events',
                        help='executor of the one-process graph, or of each node process with --processes separate')
    parser.add_argument('--clock-every', type=int, default=10, metavar='N',
                        help='the plant publishes /clock every N steps (default 10; 1 = every step, as the '
                        'offline bags). Nodes compute on the message stamps, /clock drives their clocks')
    parser.add_argument('--quiet', action='store_true', help='no node log output')


def _parameters(values: dict[str, Any]) -> list:
    from rclpy.parameter import Parameter

    return [Parameter(k, value=v) for k, v in values.items()]


def run(args: argparse.Namespace) -> int:
    """Run the live graph for one scenario and print its summary."""
    scenario = scenario_from_args(args)
    namespaces = args.namespace or ['']
    if len({ns.strip('/') for ns in namespaces}) != len(namespaces):
        raise ParameterError(f'--namespace: each robot needs its own namespace, got {namespaces}')
    if args.bag and len({bag_folder(ns) for ns in namespaces}) != len(namespaces):
        raise ParameterError(f'--namespace {namespaces}: two robots would share a bag folder '
                             f'({", ".join(bag_folder(ns) for ns in namespaces)})')
    if args.robot_payload and len(args.robot_payload) != len(namespaces):
        raise ParameterError(f'--robot-payload given {len(args.robot_payload)} times for {len(namespaces)} robots')
    if args.clock_every < 1:
        raise ParameterError(f'--clock-every {args.clock_every}: must be >= 1')
    for ns in namespaces:
        if '//' in ns or (len(ns) > 1 and ns.endswith('/')) or (ns.strip('/') and not NAMESPACE_RE.fullmatch(ns.strip('/'))):
            raise ParameterError(f'--namespace {ns!r}: not a ROS name (letters, digits and _ in /-separated '
                                 'tokens that do not start with a digit)')
    check_split(args)
    with replacing(check_outputs(args)):
        return _run_checked(args, scenario, namespaces)


def _run_checked(args: argparse.Namespace, scenario: Scenario, namespaces: list[str]) -> int:
    """`run` once the flags and the outputs are checked."""
    with compile_notice('run'):  # one line and ticks from an empty cache
        warm_kernels(scenario)  # before any node: separate node processes would miss the start-up wait compiling
    if args.processes == 'separate':
        from evarobot_lowlevel.commands.run_separate import run_separate

        result = run_separate(scenario, args, namespaces)
    else:
        result = run_one_process(scenario, args, namespaces)
    if not write_json(args.json, result):
        print_summary(result)
    return 130 if result.get('interrupted') else 0


# ---- one process ------------------------------------------------------------------------------------
def run_one_process(scenario: Scenario, args: argparse.Namespace, namespaces: list[str]) -> dict[str, Any]:
    """All nodes of every robot in this process on one executor."""
    from evarobot_lowlevel.nodes.process import Shutdown

    stop = Shutdown(deferred=True)  # a request, checked once the nodes are built and between spins
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.logging import LoggingSeverity, set_logger_level
    from rclpy.signals import SignalHandlerOptions

    from evarobot_lowlevel.nodes.controller_node import ControllerNode
    from evarobot_lowlevel.nodes.estimator_node import EstimatorNode
    from evarobot_lowlevel.nodes.plant_node import PlantNode
    from evarobot_lowlevel.nodes.recorder_node import RecorderNode
    from evarobot_lowlevel.nodes.trajectory_node import TrajectoryNode

    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    robots: list[dict[str, Any]] = []
    all_nodes: list[Any] = []
    interrupted = False
    wall0 = time.perf_counter()
    stepping_s = 0.0
    t_start = None
    try:
        if args.executor == 'events':
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        for i, ns in enumerate(namespaces):
            bag = bag_of(args, namespaces, i)
            robot_scenario = scenario
            if args.robot_payload:
                robot_scenario = scenario.with_overrides({'payload.mass_kg': args.robot_payload[i]})
            params = node_parameters(robot_scenario, args, bag)
            params['plant']['autostart'] = False
            params['plant']['clock_every_steps'] = args.clock_every
            # One process loses no message: a wall-clock wait only ends by a stall of this process (GC, disk,
            # scheduler), so wait long rather than step without the command (keeps runs deterministic).
            params['plant']['lockstep_timeout_s'] = 2.0
            params['controller']['cmd_vel_wait_s'] = 2.0
            params['plant']['publish_clock'] = i == 0  # /clock is global: the first robot's plant owns it
            robot: dict[str, Any] = {'namespace': ns}
            kinds = {'plant': PlantNode, 'controller': ControllerNode, 'estimator': EstimatorNode}
            if wants_trajectory(args):
                kinds['trajectory'] = TrajectoryNode
            if bag:
                kinds['recorder'] = RecorderNode
            for name, cls in kinds.items():
                node = cls(namespace=ns or '/', parameter_overrides=_parameters(params[name]))
                if args.quiet:
                    set_logger_level(node.get_logger().name, LoggingSeverity.WARN)
                robot[name] = node
                if name == 'recorder' and node.writer is not None:
                    node.writer.hold_failure = True  # a full disk is raised here, not inside a callback
                all_nodes.append(node)
                executor.add_node(node)
            if wants_trajectory(args):
                robot['tracker'] = Tracker(robot_scenario)
                robot['plant'].step_hook = robot['tracker']
            robots.append(robot)
        stop.deferred = False
        stop.check()
        _wait_for_discovery(executor, robots, stop)
        own = own_names([(r['namespace'], [k for k in NODE_NAMES if k in r]) for r in robots])
        watch = refuse_other_graph(executor, robots[0]['plant'], own, sole_topics(namespaces), stop)
        gc.collect()
        gc.freeze()  # the nodes' long-lived objects leave the collector's generations: no long gen-2 pauses
        for robot in robots:
            robot['done'] = False
        t_start = time.perf_counter()
        for robot in robots:
            robot['plant'].start()
        if args.mode == 'async':
            deadline = time.monotonic() + scenario.sim.duration_s + 5.0
        else:
            deadline = math.inf
        from rclpy.task import Future

        all_done = Future()
        stop.watch(robots[0]['plant'], all_done)  # a signal completes it; stop.check() below tells
        for robot in robots:
            def finished(robot=robot) -> None:
                robot['done'] = True
                if all(r['done'] for r in robots):
                    all_done.set_result(True)

            robot['plant'].on_finished = finished
        while not all_done.done() and time.monotonic() < deadline:
            executor.spin_until_future_complete(all_done, timeout_sec=0.2)
            stop.check()
            watch.check()
            _check_recorders(robots)
        stepping_s = time.perf_counter() - t_start
        _drain(executor, robots, stop)
    except KeyboardInterrupt:
        interrupted = True
        if t_start is not None:
            stepping_s = time.perf_counter() - t_start
        for robot in robots:
            if 'plant' in robot:
                robot['plant'].stop()
    finally:
        stop.ignore()  # a second Ctrl-C must not cut the bag short
        results = []
        failed: EvarobotError | None = None
        for robot in robots:
            results.append(_robot_result(robot, scenario))
            if 'recorder' in robot:
                try:
                    robot['recorder'].close()
                except EvarobotError as err:  # a full disk: the other recorders and nodes still close
                    failed = failed or err
        for node in all_nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
        if failed is not None:
            raise failed
    total_s = time.perf_counter() - wall0
    return run_result(scenario, args, results, interrupted, stepping_s, total_s, 'one process, ' + args.executor)


def _check_recorders(robots: list[dict[str, Any]]) -> None:
    """Raise the failure of a recorder whose disk filled up (it stopped writing; the run stops too)."""
    for robot in robots:
        writer = getattr(robot.get('recorder'), 'writer', None)
        if writer is not None and writer.failed is not None:
            raise writer.failed


def _wait_for_discovery(executor, robots: list[dict[str, Any]], stop, timeout_s: float = 10.0) -> None:
    """Spin until every step topic is matched to all its subscribers (nothing of step 0 is lost)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ok = True
        for robot in robots:
            rec = 1 if 'recorder' in robot else 0
            plant, ctrl, traj = robot['plant'], robot['controller'], robot.get('trajectory')
            need = [(ctrl.pub_cmd, 1 + rec), (plant.pub_volt, rec), (ctrl.pub_ref, rec),
                    (robot['estimator'].pub_mass, rec)]
            if traj is not None:
                need.append((traj.pub_cmd, 2 + rec))
            if plant.pub_driver is None:
                need.append((plant.pub_js, 2 + (traj is not None) + rec))
            else:  # the PI takes the driver's every-step stream (joint_states come slower or jittered)
                need += [(plant.pub_js, 1 + rec), (plant.pub_driver, 2)]
            if plant.pub_clock is not None:  # every node's TimeSource + the recorders, of every robot
                need.append((plant.pub_clock, sum(3 + ('trajectory' in r) + ('recorder' in r) for r in robots)))
            ok = ok and all(pub.get_subscription_count() >= n for pub, n in need)
        if ok:
            return
        executor.spin_once(timeout_sec=0.02)
        stop.check()
    raise EvarobotError('the nodes did not discover each other within 10 s (DDS on this machine?)')


def _drain(executor, robots: list[dict[str, Any]], stop, timeout_s: float = ESTIMATE_WAIT_S) -> None:
    """After the plant stopped: spin until the estimator and the recorder have everything it sent."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ready = True
        for robot in robots:
            plant, est = robot['plant'], robot['estimator']
            if est.last_stamp_ns < plant.js_last_stamp_ns:
                ready = False
            rec = robot.get('recorder')
            if rec is not None:
                js = rec.resolve_topic_name('joint_states')
                if rec.counts.get(js, 0) < plant.js_published:
                    ready = False
        if ready:
            break
        executor.spin_once(timeout_sec=0.01)
        stop.check()
    # A little more for the remaining low-rate topics in flight.
    end = time.monotonic() + 0.05
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        stop.check()
    for robot in robots:
        robot['estimator'].flush()


def _robot_result(robot: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    """Summary numbers of one robot, read from its nodes."""
    plant, est = robot.get('plant'), robot.get('estimator')
    out: dict[str, Any] = {'namespace': robot['namespace']}
    if plant is None:
        return out
    state = plant.plant.state
    props = plant.plant.params.mass_properties()
    out.update(
        steps=int(plant.plant.step_index), plant_time_s=plant.plant.step_index * scenario.sim.control_period_s,
        final_pose=[float(state[0]), float(state[1]), float(state[2])], peak_voltage_v=float(plant.peak_v),
        true_payload_kg=float(plant.plant.params.payload.mass_kg), true_mass_kg=props.mass_kg,
        timeouts=int(plant.timeouts), zero_voltage_steps=int(plant.zeroed_steps), stale_commands=int(plant.stale),
        final_twist=[float(state[3]), float(state[4])], late_steps=int(plant.late_steps),
        max_step_lag_s=plant.max_lag_ns * 1e-9,
        tracking_rms_m=robot['tracker'].rms_m if 'tracker' in robot else math.nan,
        tracking_max_m=robot['tracker'].max_m if 'tracker' in robot else math.nan,
        latency_p50_s=plant.latency_stats()[0], latency_p99_s=plant.latency_stats()[1],
        achieved_real_time_factor=plant.achieved_rtf(),
    )
    if est is not None and est.last_estimate is not None:
        e = est.last_estimate
        out.update(payload_estimate_kg=e.payload_kg, mass_std_kg=e.mass_std_kg, d_estimate_m=e.d_m,
                   inertia_estimate_kg_m2=e.inertia_kg_m2, estimator_samples=e.samples,
                   estimator_mode=e.mode, estimate_stamp_s=est.last_stamp_ns * 1e-9,
                   estimator_lost=dict(est.lost.counts))
    traj = robot.get('trajectory')
    if traj is not None:  # the excitation's seconds with its gate over 0.5, as `evarobot sim` counts them
        out.update(excitation=scenario.trajectory.excitation,
                   excitation_active_s=traj.exc.active_s if traj.exc is not None else 0.0)
    ctrl = robot.get('controller')
    if ctrl is not None:
        out.update(controller_steps=ctrl.steps, controller_waits=ctrl.waits, commands_timed_by_arrival=ctrl.arrival_timed)
    rec = robot.get('recorder')
    if rec is not None:
        out.update(bag=str(rec.path), recorded=dict(rec.counts), recorder_lost=rec.lost_total)
    return out


def print_summary(result: dict[str, Any]) -> None:
    """Summary in the style of `evarobot sim`."""
    head = 'interrupted' if result['interrupted'] else 'done'
    target = result.get('real_time_factor')
    factor = f'real-time factor {result["achieved_real_time_factor"]:.3f}' + (
        f' (target {target:g})' if target is not None else '')
    print(f'evarobot run ({result["mode"]}, {result["processes"]}): {head}, '
          f'{result["stepping_wall_s"]:.2f} s wall, {result["steps_per_s"]:.0f} steps/s, {factor}')
    for r in result['robots']:
        if 'steps' not in r:
            continue
        name = r['namespace'] or '/'
        print(f'  robot {name}: {r["plant_time_s"]:.3f} s plant time ({r["steps"]} steps)')
        if 'payload_estimate_kg' in r:
            print(f'    payload     {r["payload_estimate_kg"]:8.3f} kg  (truth {r["true_payload_kg"]:.3f} kg, '
                  f'error {r["payload_estimate_kg"] - r["true_payload_kg"]:+.3f} kg, '
                  f'std {r["mass_std_kg"]:.3f} kg, {r["estimator_mode"]})')
        if math.isfinite(r.get('tracking_rms_m', math.nan)):
            print(f'    tracking    {r["tracking_rms_m"] * 1000:8.2f} mm RMS, {r["tracking_max_m"] * 1000:.2f} mm max')
        if r.get('excitation', 'off') != 'off':
            print(f'    excitation  {r["excitation_active_s"]:8.2f} s active ({r["excitation"]})')
        print(f'    voltage     {r["peak_voltage_v"]:8.2f} V peak')
        print(f'    final pose  x {r["final_pose"][0]:.4f} m, y {r["final_pose"][1]:.4f} m, '
              f'yaw {r["final_pose"][2]:.4f} rad')
        if r['timeouts'] or r['zero_voltage_steps'] or r['stale_commands']:
            print(f'    lockstep    {r["timeouts"]} command timeouts, {r["zero_voltage_steps"]} steps at 0 V, '
                  f'{r["stale_commands"]} late commands')
        if result['mode'] == 'realtime':
            print(f'    realtime    {r["late_steps"]} late steps (more than one period behind the wall clock)')
        if result['mode'] == 'async':
            print(f'    async       {r["late_steps"]} late steps, command latency p50 '
                  f'{r["latency_p50_s"] * 1e6:.0f} us, p99 {r["latency_p99_s"] * 1e6:.0f} us')
        if 'bag' in r:
            print(f'    bag         {r["bag"]} ({sum(r["recorded"].values())} messages, '
                  f'{r.get("recorder_lost", 0)} lost)')
