"""Helpers of the node tests: start console-script nodes on a private DDS domain and talk to them."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

VENV_BIN = Path(sys.executable).parent


def dds_env(domain_id: int) -> dict[str, str]:
    """Environment of a process on its own localhost-only DDS domain."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def params_file(path: Path, values: dict[str, Any]) -> Path:
    """A ROS 2 parameter file applying `values` to every node."""
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': values}}))
    return path


class Nodes:
    """Node processes started by a test; `stop()` ends exactly those (by pid)."""

    def __init__(self, domain_id: int, tmp: Path, executor: str = 'events') -> None:
        self.env = dds_env(domain_id)
        self.env['EVAROBOT_EXECUTOR'] = executor  # the nodes' executor (nodes/process.py: make_executor)
        self.tmp = tmp
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, exe: str, params: dict[str, Any], *extra: str) -> subprocess.Popen:
        """Start console script `exe` with a parameter file of `params`."""
        pfile = params_file(self.tmp / f'{exe}.yaml', params)
        log = open(self.tmp / f'{exe}.log', 'w')  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen([str(VENV_BIN / exe), '--ros-args', '--params-file', str(pfile), *extra],
                                env=self.env, stdout=log, stderr=subprocess.STDOUT)
        self.procs[exe] = proc
        return proc

    def log(self, exe: str) -> str:
        """What a node printed so far."""
        return (self.tmp / f'{exe}.log').read_text()

    def stop(self) -> None:
        """SIGINT, then SIGKILL whatever is left, of every process this object started."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        end = time.monotonic() + 5.0
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


class Probe:
    """A test-side rclpy node in its own context on the test's domain."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout_s: float) -> bool:
        """Spin until condition() or timeout; returns condition()."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return bool(condition())

    def close(self) -> None:
        """Destroy the node and the context."""
        self.node.destroy_node()
        self.executor.shutdown()
        self.rclpy.shutdown(context=self.context)


def start_estimating_graph(nodes: Nodes, probe: Probe, params: dict[str, Any], plant: dict[str, Any] | None = None):
    """Plant, controller, estimator and trajectory in lockstep, with the probe recording what a payload-change
    test needs: estimate stamps (ns), (stamp, payload estimate kg) and (stamp, true total mass kg).

    The payload estimate is estimator/inertia's total mass less the robot's: estimator/payload_mass
    (Float64) has no stamp, and pairing it with the latest inertia stamp by arrival was off by one
    message in about a fifth of the samples (up to 1.9 kg during a change).
    """
    from geometry_msgs.msg import InertiaStamped

    from evarobot_lowlevel.model.params import RobotParams
    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import LATCHED_QOS, SLOW_QOS

    robot_kg = float(params.get('robot.mass_kg', RobotParams().mass_kg))
    stamps: list[int] = []
    est: list[tuple[int, float]] = []
    truth: list[tuple[int, float]] = []

    def on_estimate(msg: InertiaStamped) -> None:
        stamps.append(messages.ns_of(msg.header.stamp))
        est.append((stamps[-1], msg.inertia.m - robot_kg))

    probe.node.create_subscription(InertiaStamped, 'estimator/inertia', on_estimate, SLOW_QOS)
    probe.node.create_subscription(InertiaStamped, 'plant/true_inertia',
                                   lambda m: truth.append((messages.ns_of(m.header.stamp), m.inertia.m)),
                                   LATCHED_QOS)
    for exe in ('controller_node', 'estimator_node', 'trajectory_node'):
        nodes.start(exe, params)
    nodes.start('plant_node', {**params, 'wait_for_subscribers': 3, **(plant or {})})
    return stamps, est, truth


def estimator_fed_by_probe(nodes: Nodes, probe: Probe, params: dict[str, Any]):
    """estimator_node alone, the probe its plant and trajectory: (the estimator's /diagnostics values as they
    come, a joint_states publisher, a cmd_vel publisher), returned once the estimator has matched both."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState

    from evarobot_lowlevel.interfaces import contract
    from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS

    nodes.start('estimator_node', params)
    diags: list[dict[str, str]] = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.extend(
        {kv.key: kv.value for kv in s.values} for s in m.status if s.name == contract.DIAGNOSTIC_NAME),
        SLOW_QOS)
    js_pub = probe.node.create_publisher(JointState, 'joint_states', STEP_QOS)
    cmd_pub = probe.node.create_publisher(TwistStamped, 'cmd_vel', STEP_QOS)
    assert probe.spin_until(lambda: js_pub.get_subscription_count() >= 1 and cmd_pub.get_subscription_count() >= 1,
                            30), nodes.log('estimator_node')
    return diags, js_pub, cmd_pub


def steady_wheels(t_ns: int):
    """A joint_states sample stamped t_ns: both wheels at 2 rad/s with 0.1 N m of effort."""
    from sensor_msgs.msg import JointState

    from evarobot_lowlevel.nodes import messages

    js = JointState()
    messages.set_stamp(js.header.stamp, t_ns)
    js.name = list(messages.JOINT_NAMES)
    js.position, js.velocity, js.effort = [0.0, 0.0], [2.0, 2.0], [0.1, 0.1]
    return js


def watch_diagnostics(probe: Probe) -> dict[str, dict[str, str]]:
    """The latest /diagnostics values of the estimator and of the plant (keys 'estimator', 'plant'): what a
    failing estimate test says about its input (lost samples, command timeouts)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from evarobot_lowlevel.interfaces import contract
    from evarobot_lowlevel.nodes.qos import SLOW_QOS

    latest: dict[str, dict[str, str]] = {}

    def on_diag(msg) -> None:
        for st in msg.status:
            key = {contract.status_name(probe.node.get_namespace(), n): n for n in ('estimator', 'plant')}.get(st.name)
            if key:
                latest[key] = {kv.key: kv.value for kv in st.values}

    probe.node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, SLOW_QOS)
    return latest


def wait_for_plant_start(proc: subprocess.Popen) -> None:
    """Read an `evarobot run`'s stderr (text) up to its plant's start line; fail with what it printed if the
    run ended first."""
    seen: list[str] = []
    for line in proc.stderr:  # the plant's log goes to the run's stderr
        seen.append(line)
        if 'started in lockstep mode' in line or 'started in realtime mode' in line:
            return
    raise AssertionError('the run ended before its plant started:\n' + ''.join(seen))


def child_processes(proc: subprocess.Popen) -> list[tuple[int, str]]:
    """(pid, command line) of each child process of `proc`."""
    lines = subprocess.run(['ps', '-ww', '-o', 'pid=,args=', '--ppid', str(proc.pid)], capture_output=True,
                           text=True).stdout.splitlines()
    return [(int(line.split(None, 1)[0]), line.split(None, 1)[1]) for line in lines]


def publish_command(probe: Probe, stamped, unstamped, kind: str, v: float, w: float, seconds: float,
                    rate_hz: float, sim_ns) -> None:
    """Drive as a teleop for `seconds` at `rate_hz`: kind 'wall' (TwistStamped on the probe's wall clock),
    'unstamped' (Twist on cmd_vel_unstamped) or 'sim' (TwistStamped stamped sim_ns(), the graph's time)."""
    from geometry_msgs.msg import Twist, TwistStamped

    from evarobot_lowlevel.nodes import messages

    t_start = time.monotonic()
    while time.monotonic() - t_start < seconds:
        if kind == 'unstamped':
            msg = Twist()
            msg.linear.x, msg.angular.z = v, w
            unstamped.publish(msg)
        else:
            msg = TwistStamped()
            now_ns = probe.node.get_clock().now().nanoseconds if kind == 'wall' else sim_ns()
            messages.set_stamp(msg.header.stamp, now_ns)
            msg.twist.linear.x, msg.twist.angular.z = v, w
            stamped.publish(msg)
        probe.spin_until(lambda: False, 1.0 / rate_hz)
