"""`evarobot run --processes separate`: one process per node, followed by a monitor node in this process."""

from __future__ import annotations

import argparse
import math
import signal
import time
from pathlib import Path
from typing import Any

import yaml

from evarobot_lowlevel.commands.graph_check import own_names, refuse_other_graph, sole_topics
from evarobot_lowlevel.commands.run_setup import (ESTIMATE_WAIT_S, NODE_NAMES, Tracker, bag_of, node_parameters,
                                                  run_result, wants_trajectory)
from evarobot_lowlevel.errors import EvarobotError
from evarobot_lowlevel.sim.params import Scenario

MONITOR_NAME = ('evarobot_run_monitor', '/')  # this process's node (name, namespace)
DISCOVERY_WAIT_S = 120.0  # wall time for the node processes to load their kernels and find each other
ESTIMATE_SILENCE_S = 5.0  # wall time without an estimate while the plant runs that the run reports


class Monitor:
    """This process's node in a separate-processes run: starts the plants, follows the run, reads the summary.

    Per robot it keeps the plant's and the estimator's /diagnostics (statuses named by the nodes' full names,
    /plant or /robot1/plant; interfaces/contract.py),
    ground_truth at 50 Hz (tracking error against the reference, so coarser than the per-step figure of
    one process) and the estimator's topics of its namespace.
    """

    def __init__(self, node, namespaces: list[str], scenarios: list[Scenario], realtime: bool,
                 track: bool = True) -> None:
        """Subscribe each robot's ground truth, estimates and /diagnostics (`realtime`: async wall stamps)."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import InertiaStamped
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Float64

        from evarobot_lowlevel.nodes.qos import SLOW_QOS

        self.node = node
        self.track = track
        self.robots: dict[str, dict[str, Any]] = {}
        for ns, sc in zip(namespaces, scenarios):
            key = '/' + ns.strip('/') if ns.strip('/') else '/'
            r: dict[str, Any] = {'namespace': ns, 'tracker': Tracker(sc), 'diag': None, 'est': None,
                                 'payload': math.nan, 'est_diag': None, 'traj_diag': None, 'scenario': sc,
                                 'est_wall_s': None, 'gt_wall_s': None, 'gt_first_s': None, 'silence_said': False}
            if not realtime:
                r['t0_ns'] = 0  # sim-time stamps count from 0; async ones from the first ground_truth
            self.robots[key] = r
            prefix = '' if key == '/' else key
            node.create_subscription(Odometry, f'{prefix}/ground_truth', lambda m, r=r: self._on_gt(r, m),
                                     SLOW_QOS)
            node.create_subscription(InertiaStamped, f'{prefix}/estimator/inertia',
                                     lambda m, r=r: self._on_estimate(r, m), SLOW_QOS)
            node.create_subscription(Float64, f'{prefix}/estimator/payload_mass',
                                     lambda m, r=r: r.__setitem__('payload', m.data), SLOW_QOS)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, SLOW_QOS)

    def _on_estimate(self, robot: dict[str, Any], msg) -> None:
        robot['est'] = msg
        robot['est_wall_s'] = time.monotonic()
        robot['silence_said'] = False

    def _on_gt(self, robot: dict[str, Any], msg) -> None:
        from evarobot_lowlevel.nodes import messages

        robot['gt_wall_s'] = time.monotonic()
        robot['gt_first_s'] = robot['gt_first_s'] or robot['gt_wall_s']
        stamp = messages.ns_of(msg.header.stamp)
        t = stamp - robot.setdefault('t0_ns', stamp)
        period_ns = int(round(robot['scenario'].sim.control_period_s * 1e9))
        robot['tracker'](t // period_ns, (msg.pose.pose.position.x, msg.pose.pose.position.y))

    def _on_diag(self, msg) -> None:
        from evarobot_lowlevel.interfaces import contract

        for st in msg.status:
            for key, robot in self.robots.items():
                if contract.is_status_of(st.name, contract.PLANT_NODE, key):
                    robot['diag'] = {kv.key: kv.value for kv in st.values}
                elif contract.is_status_of(st.name, contract.ESTIMATOR_NODE, key):
                    robot['est_diag'] = {kv.key: kv.value for kv in st.values}
                elif contract.is_status_of(st.name, contract.TRAJECTORY_NODE, key):
                    robot['traj_diag'] = {kv.key: kv.value for kv in st.values}

    def silent_estimators(self) -> list[str]:
        """Namespaces whose estimator has sent nothing for ESTIMATE_SILENCE_S (since its latest estimate, or
        the plant's start) while their plant runs, each once per silence."""
        now = time.monotonic()
        silent = []
        for r in self.robots.values():
            since_s, gt_s = r['est_wall_s'] or r['gt_first_s'], r['gt_wall_s']
            if r['silence_said'] or gt_s is None or now - since_s < ESTIMATE_SILENCE_S or now - gt_s >= 1.0:
                continue
            r['silence_said'] = True
            silent.append(r['namespace'] or '/')
        return silent

    def plants_finished(self) -> bool:
        """Every plant reported its end."""
        return all(r['diag'] is not None and r['diag'].get('finished') == 'true' for r in self.robots.values())

    def finished(self) -> bool:
        """Every plant reported its end and every estimator its last sample."""
        if not self.plants_finished():
            return False
        for r in self.robots.values():
            d = r['diag']
            est = r['est']
            # With no trajectory the estimator keeps its newest samples until a command (none comes at
            # the end): any estimate will do, the final spin of run_separate collects the latest.
            last = int(d['steps']) if self.track else 0
            if est is None or _stamp_ns(est.header.stamp) < last * _period_ns(r['scenario']):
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
                    tracking_rms_m=r['tracker'].rms_m, tracking_max_m=r['tracker'].max_m,
                    achieved_real_time_factor=float(d.get('achieved_real_time_factor', 'nan')))
                if not self.track:
                    res.update(tracking_rms_m=math.nan, tracking_max_m=math.nan)
                else:  # the trajectory node's status, once a second: up to a second behind the end
                    mode = r['scenario'].trajectory.excitation
                    active = (r['traj_diag'] or {}).get('excitation_active_s', '0') if mode != 'off' else '0'
                    res.update(excitation=mode, excitation_active_s=float(active))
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
    """One process per node (python -m evarobot_lowlevel.nodes <name>_node), followed by a monitor node here.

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

    from evarobot_lowlevel.nodes.messages import DRIVER_TOPIC, joint_states_every_step
    from std_srvs.srv import Trigger

    from evarobot_lowlevel.nodes.process import Shutdown
    from evarobot_lowlevel.interrupts import PARENT_PID_ENV

    stop = Shutdown()  # a request, checked between spins
    procs: list[subprocess.Popen] = []
    interrupted = False
    wall0 = time.perf_counter()
    stepping_s = 0.0
    tmp = tempfile.TemporaryDirectory(prefix='evarobot_run_')
    env = dict(os.environ, EVAROBOT_EXECUTOR=args.executor, **{PARENT_PID_ENV: str(os.getpid())})
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(MONITOR_NAME[0])
    results: list[dict[str, Any]] = []
    try:
        from evarobot_lowlevel.nodes.process import make_executor

        executor = make_executor('single')
        executor.add_node(node)
        scenarios, clients, expected, own = [], [], [], {MONITOR_NAME: 1}
        # before any node process: another graph that is up would pass the start-up wait below on its own
        none_yet = own_names([(ns, list(NODE_NAMES)) for ns in namespaces], 0)
        refuse_other_graph(executor, node, {MONITOR_NAME: 1, **none_yet}, sole_topics(namespaces, 0), stop)
        for i, ns in enumerate(namespaces):
            sc = scenario
            if args.robot_payload:
                sc = scenario.with_overrides({'payload.mass_kg': args.robot_payload[i]})
            scenarios.append(sc)
            bag = bag_of(args, namespaces, i)
            params = node_parameters(sc, args, bag)
            params['plant'].update(autostart=False, clock_every_steps=args.clock_every, publish_clock=i == 0)
            names = [n for n in NODE_NAMES if (n != 'recorder' or bag) and (n != 'trajectory' or wants_trajectory(args))]
            own.update(own_names([(ns, names)]))
            for name in names:
                pfile = Path(tmp.name) / f'{i}_{name}.yaml'
                pfile.write_text(yaml.safe_dump({'/**': {'ros__parameters': params[name]}}))
                cmd = [sys.executable, '-m', 'evarobot_lowlevel.nodes', f'{name}_node', '--ros-args',
                       '--params-file', str(pfile), '-r', f'__ns:=/{ns.strip("/")}']
                if args.quiet:
                    cmd += ['--log-level', 'warn']
                procs.append(subprocess.Popen(cmd, env=env))
            prefix = '/' + ns.strip('/') if ns.strip('/') else ''
            rec = 1 if bag else 0
            traj = 1 if wants_trajectory(args) else 0
            expected.append((f'{prefix}/wheel_voltage_cmd', 1 + rec, 1))
            if traj:
                expected.append((f'{prefix}/cmd_vel', 2 + rec, 1))
            if joint_states_every_step(sc):
                expected.append((f'{prefix}/joint_states', 2 + traj + rec, 1))
            else:  # the PI takes the driver's every-step stream (joint_states come slower or jittered)
                expected += [(f'{prefix}/joint_states', 1 + rec, 1), (f'{prefix}/{DRIVER_TOPIC}', 1 + traj, 1)]
            clients.append(node.create_client(Trigger, f'{prefix}/plant/start'))
        monitor = Monitor(node, namespaces, scenarios, args.mode == 'async', track=wants_trajectory(args))
        end = time.monotonic() + DISCOVERY_WAIT_S
        while time.monotonic() < end:
            missing = [c.srv_name for c in clients if not c.service_is_ready()] + [
                t for t, subs, pubs in expected if node.count_subscribers(t) < subs or node.count_publishers(t) < pubs]
            if not missing:
                break
            if any(p.poll() is not None for p in procs):
                raise EvarobotError('a node process ended during start-up')
            executor.spin_once(timeout_sec=0.05)
            stop.check()
        else:
            raise EvarobotError(f'the node processes did not discover each other within {DISCOVERY_WAIT_S:g} s '
                                f'(still missing: {", ".join(missing)})')
        # the graph is known to this process; give every pair time to match, and look for another graph
        watch = refuse_other_graph(executor, node, own, sole_topics(namespaces), stop)
        t_start = time.perf_counter()
        futures = [c.call_async(Trigger.Request()) for c in clients]
        deadline = time.monotonic() + (scenario.sim.duration_s + 30.0 if args.mode == 'async' else math.inf)
        while not monitor.finished() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
            stop.check()
            if any(p.poll() is not None for p in procs):
                raise EvarobotError('a node process ended during the run')
            watch.check()
            for ns in monitor.silent_estimators():
                print(f'evarobot run: the estimator of {ns} has sent no estimate for {ESTIMATE_SILENCE_S:g} s '
                      'while its plant runs (stopped, far behind, or its input cut off)', file=sys.stderr)
            if monitor.plants_finished():  # the estimators' last estimates: a few seconds, not for ever
                deadline = min(deadline, time.monotonic() + ESTIMATE_WAIT_S)
        if monitor.plants_finished() and not monitor.finished():
            print(f'evarobot run: an estimator had not sent the estimate of the last step {ESTIMATE_WAIT_S:g} s '
                  'after its plant finished (its input lost or late); the summary has its latest', file=sys.stderr)
        stepping_s = time.perf_counter() - t_start
        del futures
        end = time.monotonic() + 0.5  # the recorder's last messages
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            stop.check()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        stop.ignore()  # a second Ctrl-C must not cut the bags short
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
        stop.restore()
    for i, r in enumerate(results):
        if args.bag:
            r['bag'] = bag_of(args, namespaces, i)
            r['recorded'] = _bag_counts(Path(r['bag']))
    total_s = time.perf_counter() - wall0
    return run_result(scenario, args, results, interrupted, stepping_s, total_s, 'separate, ' + args.executor)


def _bag_counts(path: Path) -> dict[str, int]:
    """Messages per topic in a closed bag's metadata (empty if it cannot be read)."""
    try:
        from rosbags.rosbag2 import Reader

        with Reader(path) as reader:
            return {c.topic: c.msgcount for c in reader.connections}
    except Exception:  # noqa: BLE001 - a summary, not a check
        return {}
