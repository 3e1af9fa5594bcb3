"""The live graph's floor: the same messages per step as `evarobot run`, through rclpy and DDS, with no work.

    .venv/bin/python bench/bench_live_floor.py [--steps 20000] [--repeats 3] [--domain N]

One process, the EventsExecutor, four nodes in lockstep like `evarobot run`'s (plant, controller,
trajectory, estimator), each topic on the graph's QoS. Every callback is raw (bytes in) and publishes
bytes serialized once before the run, so what is timed is rclpy's publish, DDS, the executor's take
and dispatch, and a Python call per message: what no change to this package's nodes can take away.
Per step, as the graph: the plant publishes wheel_voltage and joint_states (/clock every 10 steps);
on joint_states the controller publishes wheel_voltage_cmd and wheel_speed_reference, the trajectory
cmd_vel; the controller and estimator read cmd_vel, the estimator joint_states and wheel_voltage;
on wheel_voltage_cmd the plant steps. Beside it, `evarobot run` the same number of steps (no recorder),
alternated, so both see the same load; the ratio is the share of a step the package's own code takes.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import TwistStamped
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from evarobot_lowlevel.nodes.qos import CLOCK_QOS, STEP_QOS


def _payloads() -> dict[str, bytes]:
    """One serialized message of each every-step topic, of the graph's sizes."""
    js = JointState()
    js.header.frame_id = 'base_link'
    js.name = ['left_wheel_joint', 'right_wheel_joint']
    js.position, js.velocity, js.effort = [0.1, 0.2], [1.0, 2.0], [0.01, 0.02]
    arr = Float64MultiArray()
    arr.layout.dim = [MultiArrayDimension(label='left_right', size=2, stride=2)]
    arr.data = [1.0, 2.0]
    cmd = Float64MultiArray()
    cmd.layout.dim = [MultiArrayDimension(label='left_right_stamp', size=4, stride=4)]
    cmd.data = [1.0, 2.0, 3.0, 4.0]
    tw = TwistStamped()
    tw.header.frame_id = 'base_link'
    return {'js': serialize_message(js), 'volt': serialize_message(arr), 'cmd': serialize_message(cmd),
            'ref': serialize_message(arr), 'twist': serialize_message(tw), 'clock': serialize_message(Clock())}


def floor_steps(steps: int) -> tuple[float, float]:
    """Lockstep steps per wall second of the bare graph, and its CPU µs per step (rclpy initialised)."""
    data = _payloads()
    plant, controller, trajectory, estimator = (Node(n) for n in ('plant', 'controller', 'trajectory', 'estimator'))
    pub_js = plant.create_publisher(JointState, 'joint_states', STEP_QOS)
    pub_volt = plant.create_publisher(Float64MultiArray, 'wheel_voltage', STEP_QOS)
    pub_clock = plant.create_publisher(Clock, '/clock', CLOCK_QOS)
    pub_cmd = controller.create_publisher(Float64MultiArray, 'wheel_voltage_cmd', STEP_QOS)
    pub_ref = controller.create_publisher(Float64MultiArray, 'wheel_speed_reference', STEP_QOS)
    pub_twist = trajectory.create_publisher(TwistStamped, 'cmd_vel', STEP_QOS)
    state = {'k': 0, 'done': False}

    def step() -> None:
        k = state['k']
        if k >= steps:
            state['done'] = True
            return
        state['k'] = k + 1
        pub_volt.publish(data['volt'])
        if k % 10 == 0:
            pub_clock.publish(data['clock'])
        pub_js.publish(data['js'])

    def on_js_controller(raw: bytes) -> None:
        pub_cmd.publish(data['cmd'])
        pub_ref.publish(data['ref'])

    def nothing(raw: bytes) -> None:
        return None

    plant.create_subscription(Float64MultiArray, 'wheel_voltage_cmd', lambda raw: step(), STEP_QOS, raw=True)
    controller.create_subscription(JointState, 'joint_states', on_js_controller, STEP_QOS, raw=True)
    controller.create_subscription(TwistStamped, 'cmd_vel', nothing, STEP_QOS, raw=True)
    trajectory.create_subscription(JointState, 'joint_states', lambda raw: pub_twist.publish(data['twist']),
                                   STEP_QOS, raw=True)
    estimator.create_subscription(JointState, 'joint_states', nothing, STEP_QOS, raw=True)
    estimator.create_subscription(Float64MultiArray, 'wheel_voltage', nothing, STEP_QOS, raw=True)
    estimator.create_subscription(TwistStamped, 'cmd_vel', nothing, STEP_QOS, raw=True)
    for node in (controller, trajectory, estimator):
        node.create_subscription(Clock, '/clock', nothing, CLOCK_QOS, raw=True)
    executor = EventsExecutor()
    nodes = (plant, controller, trajectory, estimator)
    for node in nodes:
        executor.add_node(node)
    deadline = time.monotonic() + 30.0
    while (pub_js.get_subscription_count() < 3 or pub_cmd.get_subscription_count() < 1
           or pub_twist.get_subscription_count() < 2) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    start, cpu0 = time.perf_counter(), time.process_time()
    step()
    while not state['done']:
        executor.spin_once(timeout_sec=1.0)
    elapsed, cpu_s = time.perf_counter() - start, time.process_time() - cpu0
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    return state['k'] / elapsed, 1e6 * cpu_s / state['k']


def _floor_child(steps: int) -> tuple[float, float]:
    """`floor_steps` in a fresh process (its own participant, as `evarobot run` has)."""
    proc = subprocess.run([sys.executable, __file__, '--child', str(steps)], capture_output=True, text=True,
                          check=True)
    rate, cpu_us = proc.stdout.strip().splitlines()[-1].split()
    return float(rate), float(cpu_us)


def _package_run(steps: int) -> tuple[float, float]:
    """`evarobot run` lockstep steps/s for `steps` steps (one process, its defaults, no recorder), and the
    process's CPU seconds (start-up included)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run.json'
        cmd = [sys.executable, '-m', 'evarobot_lowlevel', 'run', '--quiet', '--duration', f'{steps / 1000:g}',
               '--json', str(out)]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu_s = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        return float(json.loads(out.read_text())['steps_per_s']), cpu_s


def _package_steps(steps: int) -> tuple[float, float]:
    """`evarobot run`'s steps/s for `steps` steps, and its CPU µs per step: the CPU of a run of `steps`
    less that of a run of `steps // 5`, over the steps between (start-up and compiled-cache loading cancel)."""
    short_rate, short_cpu = _package_run(steps // 5)
    rate, cpu = _package_run(steps)
    return rate, 1e6 * (cpu - short_cpu) / (steps - steps // 5)


def main() -> int:
    """Print the floor and the package's steps/s side by side."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID') or os.getpid() % 101 + 1))
    parser.add_argument('--child', type=int, default=0, help=argparse.SUPPRESS)
    opts = parser.parse_args()
    if opts.child:
        rclpy.init()
        rate, cpu_us = floor_steps(opts.child)
        print(rate, cpu_us)
        rclpy.shutdown()
        return 0
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(opts.domain))
    floors, ours = [], []
    load0 = os.getloadavg()[0]
    for _ in range(opts.repeats):
        floors.append(_floor_child(opts.steps))
        ours.append(_package_steps(opts.steps))
    print(f'lockstep, {opts.steps} steps, one process, EventsExecutor; load {load0:.1f} -> '
          f'{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (CPU per step is the figure to compare under load)')
    for label, runs in (('bare graph, the same messages, no work', floors), ('evarobot run', ours)):
        cpu = sorted(c for _, c in runs)
        print(f'  {label:40s} {max(r for r, _ in runs):7.0f} steps/s best; CPU {cpu[len(cpu) // 2]:6.1f} us/step '
              f'median (runs: {", ".join(f"{r:.0f}/s {c:.0f} us" for r, c in runs)})')
    ratio = sorted(o[1] / f[1] for o, f in zip(ours, floors))
    print(f'  CPU per step, evarobot run / bare graph: median {ratio[len(ratio) // 2]:.2f}; a step of the bare '
          f'graph\'s CPU is {1e6 / sorted(c for _, c in floors)[len(floors) // 2]:.0f} steps per CPU second')
    return 0


if __name__ == '__main__':
    sys.exit(main())
