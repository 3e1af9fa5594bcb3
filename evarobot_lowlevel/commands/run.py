"""`evarobot run`: the live ROS 2 graph (plant, controller, estimator, trajectory, recorder) for one scenario.

Default: all five nodes in this process on one executor (EventsExecutor; measured fastest, see
bench/bench_graph.py: ~6 800 lockstep steps/s here against ~1 300 for one process per node), in lockstep
on the plant's stamps (/clock every --clock-every steps). `--processes separate` starts one process per
node (python -m evarobot_lowlevel.nodes.<name>_node, executor --executor) and follows the run from a
monitor node here. Ctrl-C or SIGTERM stops everything and leaves a complete bag.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import signal
import time
from pathlib import Path
from typing import Any

import yaml

from evarobot_lowlevel.errors import EvarobotError, ParameterError
from evarobot_lowlevel.commands.common import add_scenario_arguments
from evarobot_lowlevel.commands.common import scenario_from_args as common_scenario_from_args
from evarobot_lowlevel.sim.params import Scenario

NODE_NAMES = ('plant', 'controller', 'estimator', 'trajectory', 'recorder')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of `evarobot run`."""
    add_scenario_arguments(parser)  # --payload, --duration, --seed, --noise-std, --estimator, --params, ...
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                        help='lockstep: as fast as the graph allows on the plant clock; realtime: wall clock')
    parser.add_argument('--bag', metavar='DIR', help='record every contract topic into this new bag folder')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap', help='bag storage')
    parser.add_argument('--namespace', metavar='NS', action='append',
                        help='robot namespace (repeat for several robots on one domain)')
    parser.add_argument('--robot-payload', metavar='KG', type=float, action='append',
                        help='payload of each robot, in --namespace order (repeat; default --payload for all)')
    parser.add_argument('--processes', choices=('one', 'separate'), default='one',
                        help='one process with one executor (default, faster) or one process per node')
    parser.add_argument('--executor', choices=('events', 'single'), default='events',
                        help='executor of the one-process graph, or of each node process with --processes separate')
    parser.add_argument('--set', metavar='NAME=VALUE', action='append', default=[],
                        help='any core parameter, e.g. --set payload.com_x_m=-0.1 (repeatable)')
    parser.add_argument('--clock-every', type=int, default=10, metavar='N',
                        help='lockstep: the plant publishes /clock every N steps (default 10; 1 = every step, '
                        'as the offline bags). Nodes compute on the message stamps, /clock only drives logs')
    parser.add_argument('--json', metavar='FILE', help='also write the summary as JSON')
    parser.add_argument('--quiet', action='store_true', help='no node log output')


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Scenario of the flags and --set NAME=VALUE items (validated: a bad value raises ParameterError)."""
    overrides: dict[str, Any] = {}
    for item in args.set:
        name, sep, text = item.partition('=')
        if not sep:
            raise ParameterError(f'--set {item!r}: expected NAME=VALUE')
        overrides[name.strip()] = yaml.safe_load(text)
    return common_scenario_from_args(args, overrides)


def node_parameters(scenario: Scenario, mode: str, bag: str | None, storage: str) -> dict[str, dict[str, Any]]:
    """Parameters of each node (the scenario's values plus each node's own)."""
    flat = scenario.to_flat()
    lockstep = mode == 'lockstep'
    common = {**flat, 'use_sim_time': lockstep}
    out = {name: dict(common) for name in NODE_NAMES}
    out['plant'].update(mode=mode)
    out['controller'].update(sync_cmd_vel=lockstep)
    out['recorder'] = {'use_sim_time': lockstep, 'bag_path': bag or '', 'storage': storage}
    return out


def _filter(node, values: dict[str, Any]) -> list:
    from rclpy.parameter import Parameter

    return [Parameter(k, value=v) for k, v in values.items()]


class Tracker:
    """Position error of the plant against the reference at every step (the summary's tracking RMS)."""

    def __init__(self, scenario: Scenario) -> None:
        from evarobot_lowlevel.trajectory import Trajectory

        self.trajectory = Trajectory(scenario.trajectory)
        self.period_s = scenario.sim.control_period_s
        self.sumsq, self.count, self.max_m = 0.0, 0, 0.0

    def __call__(self, step: int, state) -> None:
        x, y, _, _, _ = self.trajectory.at(step * self.period_s)
        err2 = (state[0] - x) ** 2 + (state[1] - y) ** 2
        self.sumsq += err2
        self.count += 1
        self.max_m = max(self.max_m, math.sqrt(err2))

    @property
    def rms_m(self) -> float:
        return math.sqrt(self.sumsq / self.count) if self.count else math.nan


def _raise_interrupt(signum, frame) -> None:  # noqa: ARG001 - signal handler signature
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Run the live graph for one scenario and print its summary."""
    scenario = scenario_from_args(args)
    namespaces = args.namespace or ['']
    if len(set(namespaces)) != len(namespaces):
        raise ParameterError(f'--namespace: each robot needs its own namespace, got {namespaces}')
    if args.robot_payload and len(args.robot_payload) != len(namespaces):
        raise ParameterError(f'--robot-payload given {len(args.robot_payload)} times for {len(namespaces)} robots')
    if args.bag and Path(args.bag).exists():
        raise EvarobotError(f'{args.bag}: exists already, not overwriting')
    if args.bag and not Path(args.bag).resolve().parent.is_dir():
        raise EvarobotError(f'{args.bag}: parent folder does not exist')
    if args.processes == 'separate':
        result = run_separate(scenario, args, namespaces)
    else:
        result = run_one_process(scenario, args, namespaces)
    print_summary(result)
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 130 if result.get('interrupted') else 0


# ---- one process ------------------------------------------------------------------------------------
def run_one_process(scenario: Scenario, args: argparse.Namespace, namespaces: list[str]) -> dict[str, Any]:
    """All nodes of every robot in this process on one executor."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.logging import LoggingSeverity, set_logger_level
    from rclpy.signals import SignalHandlerOptions

    from evarobot_lowlevel.nodes.controller_node import ControllerNode
    from evarobot_lowlevel.nodes.estimator_node import EstimatorNode
    from evarobot_lowlevel.nodes.plant_node import PlantNode
    from evarobot_lowlevel.nodes.recorder_node import RecorderNode
    from evarobot_lowlevel.nodes.trajectory_node import TrajectoryNode

    previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    robots: list[dict[str, Any]] = []
    all_nodes: list[Any] = []
    interrupted = False
    wall0 = time.perf_counter()
    stepping_s = 0.0
    try:
        if args.executor == 'events':
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        for i, ns in enumerate(namespaces):
            bag = None
            if args.bag:
                bag = args.bag if len(namespaces) == 1 else str(Path(args.bag) / f'robot{i}_{ns.strip("/") or "root"}')
                if len(namespaces) > 1:
                    Path(args.bag).mkdir(exist_ok=True)
            robot_scenario = scenario
            if args.robot_payload:
                robot_scenario = scenario.with_overrides({'payload.mass_kg': args.robot_payload[i]})
            params = node_parameters(robot_scenario, args.mode, bag, args.storage)
            params['plant']['autostart'] = False
            params['plant']['clock_every_steps'] = args.clock_every
            # One process loses no message: a wall-clock wait only ends by a stall of this process (GC, disk,
            # scheduler), so wait long rather than step without the command (keeps runs deterministic).
            params['plant']['lockstep_timeout_s'] = 2.0
            params['controller']['cmd_vel_wait_s'] = 2.0
            params['plant']['publish_clock'] = i == 0  # /clock is global: the first robot's plant owns it
            robot: dict[str, Any] = {'namespace': ns}
            kinds = {'plant': PlantNode, 'controller': ControllerNode, 'estimator': EstimatorNode,
                     'trajectory': TrajectoryNode}
            if bag:
                kinds['recorder'] = RecorderNode
            for name, cls in kinds.items():
                node = cls(namespace=ns or '/', parameter_overrides=_filter(None, params[name]))
                if args.quiet:
                    set_logger_level(node.get_logger().name, LoggingSeverity.WARN)
                robot[name] = node
                all_nodes.append(node)
                executor.add_node(node)
            robot['tracker'] = Tracker(robot_scenario)
            robot['plant'].step_hook = robot['tracker']
            robots.append(robot)
        _wait_for_discovery(executor, robots)
        gc.collect()
        gc.freeze()  # the nodes' long-lived objects leave the collector's generations: no long gen-2 pauses
        for robot in robots:
            robot['done'] = False
        t_start = time.perf_counter()
        for robot in robots:
            robot['plant'].start()
        if args.mode == 'realtime':
            deadline = time.monotonic() + scenario.sim.duration_s + 5.0
        else:
            deadline = math.inf
        from rclpy.task import Future

        all_done = Future()
        for robot in robots:
            def finished(robot=robot) -> None:
                robot['done'] = True
                if all(r['done'] for r in robots):
                    all_done.set_result(True)

            robot['plant'].on_finished = finished
        while not all_done.done() and time.monotonic() < deadline:
            executor.spin_until_future_complete(all_done, timeout_sec=0.5)
        stepping_s = time.perf_counter() - t_start
        _drain(executor, robots)
    except KeyboardInterrupt:
        interrupted = True
        for robot in robots:
            if 'plant' in robot:
                robot['plant'].stop()
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        results = []
        for robot in robots:
            results.append(_robot_result(robot, scenario))
            if 'recorder' in robot:
                robot['recorder'].close()
        for node in all_nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    total_s = time.perf_counter() - wall0
    return _result(scenario, args, results, interrupted, stepping_s, total_s, 'one process, ' + args.executor)


def _wait_for_discovery(executor, robots: list[dict[str, Any]], timeout_s: float = 10.0) -> None:
    """Spin until every step topic is matched to all its subscribers (nothing of step 0 is lost)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        ok = True
        for robot in robots:
            rec = 1 if 'recorder' in robot else 0
            plant, ctrl, traj = robot['plant'], robot['controller'], robot['trajectory']
            need = [(ctrl.pub_cmd, 1 + rec), (traj.pub_cmd, 2 + rec),
                    (plant.pub_volt, rec), (ctrl.pub_ref, rec), (robot['estimator'].pub_mass, rec)]
            if plant.pub_driver is None:
                need.append((plant.pub_js, 3 + rec))
            else:  # the PI takes the driver's every-step stream (joint_states come slower or jittered)
                need += [(plant.pub_js, 1 + rec), (plant.pub_driver, 2)]
            if plant.pub_clock is not None:  # every node's TimeSource + the recorders, of every robot
                need.append((plant.pub_clock, sum(4 + ('recorder' in r) for r in robots)))
            ok = ok and all(pub.get_subscription_count() >= n for pub, n in need)
        if ok:
            return
        executor.spin_once(timeout_sec=0.02)
    raise EvarobotError('the nodes did not discover each other within 10 s (DDS on this machine?)')


def _drain(executor, robots: list[dict[str, Any]], timeout_s: float = 5.0) -> None:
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
    # A little more for the remaining low-rate topics in flight.
    end = time.monotonic() + 0.05
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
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
        late_steps=int(plant.late_steps), tracking_rms_m=robot['tracker'].rms_m,
        tracking_max_m=robot['tracker'].max_m, latency_p50_s=plant.latency_stats()[0],
        latency_p99_s=plant.latency_stats()[1],
    )
    if est is not None and est.last_estimate is not None:
        e = est.last_estimate
        out.update(payload_estimate_kg=e.payload_kg, mass_std_kg=e.mass_std_kg, d_estimate_m=e.d_m,
                   inertia_estimate_kg_m2=e.inertia_kg_m2, estimator_samples=e.samples,
                   estimator_mode=e.mode, estimate_stamp_s=est.last_stamp_ns * 1e-9)
    ctrl = robot.get('controller')
    if ctrl is not None:
        out.update(controller_steps=ctrl.steps, controller_waits=ctrl.waits)
    rec = robot.get('recorder')
    if rec is not None:
        out.update(bag=str(rec.path), recorded=dict(rec.counts))
    return out


def _result(scenario: Scenario, args: argparse.Namespace, robots: list[dict[str, Any]], interrupted: bool,
            stepping_s: float, total_s: float, how: str) -> dict[str, Any]:
    steps = sum(r.get('steps', 0) for r in robots)
    return {
        'mode': args.mode, 'processes': how, 'interrupted': interrupted, 'stepping_wall_s': stepping_s,
        'total_wall_s': total_s, 'steps_per_s': steps / stepping_s if stepping_s > 0 else math.nan,
        'duration_s': scenario.sim.duration_s, 'robots': robots,
    }


def print_summary(result: dict[str, Any]) -> None:
    """Summary in the style of `evarobot sim`."""
    head = 'interrupted' if result['interrupted'] else 'done'
    print(f'evarobot run ({result["mode"]}, {result["processes"]}): {head}, '
          f'{result["stepping_wall_s"]:.2f} s wall, {result["steps_per_s"]:.0f} steps/s')
    for r in result['robots']:
        if 'steps' not in r:
            continue
        name = r['namespace'] or '/'
        print(f'  robot {name}: {r["plant_time_s"]:.3f} s plant time ({r["steps"]} steps)')
        if 'payload_estimate_kg' in r:
            print(f'    payload     {r["payload_estimate_kg"]:8.3f} kg  (truth {r["true_payload_kg"]:.3f} kg, '
                  f'error {r["payload_estimate_kg"] - r["true_payload_kg"]:+.3f} kg, '
                  f'std {r["mass_std_kg"]:.3f} kg, {r["estimator_mode"]})')
        print(f'    tracking    {r["tracking_rms_m"] * 1000:8.2f} mm RMS, {r["tracking_max_m"] * 1000:.2f} mm max')
        print(f'    voltage     {r["peak_voltage_v"]:8.2f} V peak')
        print(f'    final pose  x {r["final_pose"][0]:.4f} m, y {r["final_pose"][1]:.4f} m, '
              f'yaw {r["final_pose"][2]:.4f} rad')
        if r['timeouts'] or r['zero_voltage_steps'] or r['stale_commands']:
            print(f'    lockstep    {r["timeouts"]} command timeouts, {r["zero_voltage_steps"]} steps at 0 V, '
                  f'{r["stale_commands"]} late commands')
        if result['mode'] == 'realtime':
            print(f'    realtime    {r["late_steps"]} late steps, command latency p50 '
                  f'{r["latency_p50_s"] * 1e6:.0f} us, p99 {r["latency_p99_s"] * 1e6:.0f} us')
        if 'bag' in r:
            print(f'    bag         {r["bag"]} ({sum(r["recorded"].values())} messages)')


# ---- separate processes -----------------------------------------------------------------------------
NODE_MODULES = {name: f'evarobot_lowlevel.nodes.{name}_node' for name in NODE_NAMES}


class Monitor:
    """This process's node in a separate-processes run: starts the plants, follows the run, reads the summary.

    Per robot it keeps the plant's /diagnostics (status named evarobot_lowlevel/plant, key `namespace`),
    ground_truth at 50 Hz (tracking error against the reference, so coarser than the per-step figure of
    one process) and the estimator's topics of its namespace.
    """

    def __init__(self, node, namespaces: list[str], scenarios: list[Scenario], realtime: bool) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import InertiaStamped
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Float64

        from evarobot_lowlevel.nodes import common

        self.node = node
        self.robots: dict[str, dict[str, Any]] = {}
        for ns, sc in zip(namespaces, scenarios):
            key = '/' + ns.strip('/') if ns.strip('/') else '/'
            r: dict[str, Any] = {'namespace': ns, 'tracker': Tracker(sc), 'diag': None, 'est': None,
                                 'payload': math.nan, 'est_diag': None, 'scenario': sc}
            if not realtime:
                r['t0_ns'] = 0  # lockstep stamps count from 0; realtime ones from the first ground_truth
            self.robots[key] = r
            prefix = '' if key == '/' else key
            node.create_subscription(Odometry, f'{prefix}/ground_truth', lambda m, r=r: self._on_gt(r, m),
                                     common.SLOW_QOS)
            node.create_subscription(InertiaStamped, f'{prefix}/estimator/inertia',
                                     lambda m, r=r: r.__setitem__('est', m), common.SLOW_QOS)
            node.create_subscription(Float64, f'{prefix}/estimator/payload_mass',
                                     lambda m, r=r: r.__setitem__('payload', m.data), common.SLOW_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, common.SLOW_QOS)

    def _on_gt(self, robot: dict[str, Any], msg) -> None:
        from evarobot_lowlevel.nodes import common

        stamp = common.ns_of(msg.header.stamp)
        t = stamp - robot.setdefault('t0_ns', stamp)
        period_ns = int(round(robot['scenario'].sim.control_period_s * 1e9))
        robot['tracker'](t // period_ns, (msg.pose.pose.position.x, msg.pose.pose.position.y))

    def _on_diag(self, msg) -> None:
        from evarobot_lowlevel.bag import contract

        for st in msg.status:
            values = {kv.key: kv.value for kv in st.values}
            if st.name == 'evarobot_lowlevel/plant' and values.get('namespace') in self.robots:
                self.robots[values['namespace']]['diag'] = values
            elif st.name == contract.DIAGNOSTIC_NAME and len(self.robots) == 1:
                next(iter(self.robots.values()))['est_diag'] = values

    def finished(self) -> bool:
        """Every plant reported its end and every estimator its last sample."""
        for r in self.robots.values():
            d = r['diag']
            if d is None or d.get('finished') != 'true':
                return False
            est = r['est']
            if est is None or _stamp_ns(est.header.stamp) < int(d['steps']) * _period_ns(r['scenario']):
                return False
        return True

    def results(self) -> list[dict[str, Any]]:
        """Summary numbers of each robot (the keys of the one-process run where they are known)."""
        out = []
        for r in self.robots.values():
            res: dict[str, Any] = {'namespace': r['namespace']}
            d = r['diag']
            if d is not None:
                steps = int(d['steps'])
                res.update(
                    steps=steps, plant_time_s=steps * r['scenario'].sim.control_period_s,
                    final_pose=[float(v) for v in d['pose'].split(',')], peak_voltage_v=float(d['peak_voltage_v']),
                    true_payload_kg=float(d['true_payload_kg']), true_mass_kg=float(d['true_mass_kg']),
                    timeouts=int(d['timeouts']), zero_voltage_steps=int(d['zero_voltage_steps']),
                    stale_commands=int(d['stale_commands']), late_steps=int(d['late_steps']),
                    latency_p50_s=float(d['command_latency_p50_s']), latency_p99_s=float(d['command_latency_p99_s']),
                    tracking_rms_m=r['tracker'].rms_m, tracking_max_m=r['tracker'].max_m)
            est = r['est']
            if est is not None:
                ed = r['est_diag'] or {}
                res.update(payload_estimate_kg=float(r['payload']), d_estimate_m=-est.inertia.com.x,
                           inertia_estimate_kg_m2=est.inertia.izz, estimate_stamp_s=_stamp_ns(est.header.stamp) * 1e-9,
                           mass_std_kg=float(ed.get('mass_std_kg', 'nan')),
                           estimator_samples=int(ed['samples']) if 'samples' in ed else None,
                           estimator_mode=ed.get('mode', r['scenario'].estimator.mode))
            out.append(res)
        return out


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _period_ns(scenario: Scenario) -> int:
    return int(round(scenario.sim.control_period_s * 1e9))


def run_separate(scenario: Scenario, args: argparse.Namespace, namespaces: list[str]) -> dict[str, Any]:
    """One process per node (python -m evarobot_lowlevel.nodes.<name>_node), followed by a monitor node here.

    Each node gets a parameter file and `-r __ns:=` for its robot; the executor of the node processes is
    --executor (EVAROBOT_EXECUTOR). The plants start (service plant/start) once the monitor sees every
    endpoint of the graph; at the end, or on Ctrl-C/SIGTERM, every child gets SIGINT (the recorder closes
    its bag), and whatever is still running 10 s later is killed.
    """
    import os
    import subprocess
    import sys
    import tempfile

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger

    previous_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    procs: list[subprocess.Popen] = []
    interrupted = False
    wall0 = time.perf_counter()
    stepping_s = 0.0
    tmp = tempfile.TemporaryDirectory(prefix='evarobot_run_')
    env = dict(os.environ, EVAROBOT_EXECUTOR=args.executor)
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('evarobot_run_monitor')
    results: list[dict[str, Any]] = []
    try:
        from evarobot_lowlevel.nodes.common import DRIVER_TOPIC, joint_states_every_step, make_executor

        executor = make_executor('single')
        executor.add_node(node)
        scenarios, clients, expected = [], [], []
        for i, ns in enumerate(namespaces):
            sc = scenario
            if args.robot_payload:
                sc = scenario.with_overrides({'payload.mass_kg': args.robot_payload[i]})
            scenarios.append(sc)
            bag = None
            if args.bag:
                bag = args.bag if len(namespaces) == 1 else str(Path(args.bag) / f'robot{i}_{ns.strip("/") or "root"}')
                if len(namespaces) > 1:
                    Path(args.bag).mkdir(exist_ok=True)
            params = node_parameters(sc, args.mode, bag, args.storage)
            params['plant'].update(autostart=False, clock_every_steps=args.clock_every, publish_clock=i == 0)
            names = [n for n in NODE_NAMES if n != 'recorder' or bag]
            for name in names:
                pfile = Path(tmp.name) / f'{i}_{name}.yaml'
                pfile.write_text(yaml.safe_dump({'/**': {'ros__parameters': params[name]}}))
                cmd = [sys.executable, '-m', NODE_MODULES[name], '--ros-args', '--params-file', str(pfile),
                       '-r', f'__ns:=/{ns.strip("/")}']
                if args.quiet:
                    cmd += ['--log-level', 'warn']
                procs.append(subprocess.Popen(cmd, env=env))
            prefix = '/' + ns.strip('/') if ns.strip('/') else ''
            rec = 1 if bag else 0
            expected += [(f'{prefix}/wheel_voltage_cmd', 1 + rec, 1), (f'{prefix}/cmd_vel', 2 + rec, 1)]
            if joint_states_every_step(sc):
                expected.append((f'{prefix}/joint_states', 3 + rec, 1))
            else:  # the PI takes the driver's every-step stream (joint_states come slower or jittered)
                expected += [(f'{prefix}/joint_states', 1 + rec, 1), (f'{prefix}/{DRIVER_TOPIC}', 2, 1)]
            clients.append(node.create_client(Trigger, f'{prefix}/plant/start'))
        monitor = Monitor(node, namespaces, scenarios, args.mode == 'realtime')
        end = time.monotonic() + 30.0
        while time.monotonic() < end:
            ok = all(c.service_is_ready() for c in clients) and all(
                node.count_subscribers(t) >= subs and node.count_publishers(t) >= pubs for t, subs, pubs in expected)
            if ok:
                break
            if any(p.poll() is not None for p in procs):
                raise EvarobotError('a node process ended during start-up')
            executor.spin_once(timeout_sec=0.05)
        else:
            raise EvarobotError('the node processes did not discover each other within 30 s')
        end = time.monotonic() + 0.5  # the graph is known to this process; give every pair time to match
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        t_start = time.perf_counter()
        futures = [c.call_async(Trigger.Request()) for c in clients]
        deadline = time.monotonic() + (scenario.sim.duration_s + 30.0 if args.mode == 'realtime' else math.inf)
        while not monitor.finished() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            if any(p.poll() is not None for p in procs):
                raise EvarobotError('a node process ended during the run')
        stepping_s = time.perf_counter() - t_start
        del futures
        end = time.monotonic() + 0.5  # the recorder's last messages
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        signal.signal(signal.SIGTERM, previous_term)
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        end = time.monotonic() + 10.0
        for proc in procs:
            try:
                proc.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        try:
            results = monitor.results()  # noqa: F821 - unset when start-up failed
        except NameError:
            results = []
        node.destroy_node()
        rclpy.try_shutdown()
        tmp.cleanup()
    for r, ns in zip(results, namespaces):
        if args.bag:
            r['bag'] = args.bag if len(namespaces) == 1 else str(Path(args.bag) / f'robot{namespaces.index(ns)}_'
                                                               f'{ns.strip("/") or "root"}')
            r['recorded'] = _bag_counts(Path(r['bag']))
    total_s = time.perf_counter() - wall0
    return _result(scenario, args, results, interrupted, stepping_s, total_s, 'separate, ' + args.executor)


def _bag_counts(path: Path) -> dict[str, int]:
    """Messages per topic in a closed bag's metadata (empty if it cannot be read)."""
    try:
        from rosbags.rosbag2 import Reader

        with Reader(path) as reader:
            return {c.topic: c.msgcount for c in reader.connections}
    except Exception:  # noqa: BLE001 - a summary, not a check
        return {}
