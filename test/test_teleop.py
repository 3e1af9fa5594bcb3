"""Driving by hand: `evarobot run --trajectory none` follows an outside node's cmd_vel (TwistStamped) and
cmd_vel_unstamped (Twist), stamped on wall time, on the graph's sim time, or not at all; the robot is at rest
1 s after the commands stop (cmd_vel timeout, then braking within the acceleration limits).

Without the disturbance, so that "at rest" is exact (with it the wheels jitter by a few mm/s about 0).
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
from pathlib import Path

import pytest

from conftest import PYTHON, ROOT, ros_env
from dds_domains import free_domain
from test_nodes_harness import Probe, publish_command

pytest.importorskip('rclpy')

from geometry_msgs.msg import Twist, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402
from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS  # noqa: E402

# (how it is sent, v m/s, w rad/s): TwistStamped on wall time (a teleop without use_sim_time), a Twist on
# cmd_vel_unstamped (teleop_twist_keyboard's default message), TwistStamped on the graph's sim time.
PHASES = [('wall', 0.4, 0.3), ('unstamped', -0.3, -0.6), ('sim', 0.25, 0.8)]
DRIVE_S, REST_S, RATE_HZ = 2.0, 1.3, 20.0
REST_V, REST_W = 0.005, 0.01  # at rest: the PI's settling after braking is below 1 mm/s, 1 mrad/s here


def _window_mean(samples: list[tuple[int, float, float]], start_ns: int, end_ns: int) -> tuple[float, float]:
    inside = [(v, w) for t, v, w in samples if start_ns <= t <= end_ns]
    assert len(inside) >= 10, (start_ns, end_ns, len(samples))
    return sum(v for v, _ in inside) / len(inside), sum(w for _, w in inside) / len(inside)


def test_teleop_commands_followed_and_robot_at_rest_after_they_stop(tmp_path: Path) -> None:
    domain = free_domain()
    out = tmp_path / 'run.json'
    duration = 60.0  # ended by Ctrl-C once the phases are done, as a user would
    proc = subprocess.Popen([PYTHON, '-m', 'evarobot_lowlevel', 'run', '--trajectory', 'none', '--mode', 'realtime',
                             '--duration', str(duration), '--noise-std', '0', '--quiet', '--json', str(out)],
                            cwd=ROOT, env=ros_env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    probe = Probe(domain)
    try:
        gt: list[tuple[int, float, float]] = []  # (sim stamp, v, w) of the true body twist at 50 Hz
        probe.node.create_subscription(Odometry, 'ground_truth', lambda m: gt.append(
            (messages.ns_of(m.header.stamp), m.twist.twist.linear.x, m.twist.twist.angular.z)), SLOW_QOS)
        refs: list[tuple[int, float, float]] = []  # (stamp, left, right) wheel speed references
        probe.node.create_subscription(JointState, 'wheel_speed_reference', lambda m: refs.append(
            (messages.ns_of(m.header.stamp), *m.velocity)), STEP_QOS)
        stamped = probe.node.create_publisher(TwistStamped, 'cmd_vel', 10)
        unstamped = probe.node.create_publisher(Twist, 'cmd_vel_unstamped', 10)
        assert probe.spin_until(lambda: len(gt) > 25 and stamped.get_subscription_count() >= 2
                                and unstamped.get_subscription_count() >= 2, 60), proc.poll()
        assert max(abs(v) + abs(w) for _, v, w in gt) < 1e-6  # at rest before any command
        windows = []
        for kind, v, w in PHASES:
            first_ns = gt[-1][0]
            publish_command(probe, stamped, unstamped, kind, v, w, DRIVE_S, RATE_HZ, lambda: gt[-1][0])
            last_ns = gt[-1][0]  # sim time of (about) the last command
            windows.append((kind, v, w, first_ns, last_ns))
            # Rest in sim time (the graph may run slower than the wall clock on a loaded machine).
            assert probe.spin_until(lambda: gt[-1][0] >= last_ns + int(REST_S * 1e9), 30)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130, proc.stderr.read()  # interrupted: exit 130, summary written
        assert 'Traceback' not in proc.stderr.read()
        summary = json.loads(out.read_text())
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
        probe.close()
    for kind, v, w, first_ns, last_ns in windows:
        # Steady state: the second half of the driving phase (the ramp at the acceleration limit is < 0.2 s).
        mean_v, mean_w = _window_mean(gt, (first_ns + last_ns) // 2, last_ns)
        assert mean_v == pytest.approx(v, rel=0.05), (kind, mean_v, v)
        assert mean_w == pytest.approx(w, rel=0.05), (kind, mean_w, w)
        rest = [(t, vv, ww) for t, vv, ww in gt if last_ns + 1_000_000_000 <= t <= last_ns + 1_200_000_000]
        assert rest and all(abs(vv) < REST_V and abs(ww) < REST_W for _, vv, ww in rest), (kind, rest[:3])
        rest_refs = [r for r in refs if last_ns + 1_000_000_000 <= r[0] <= last_ns + 1_200_000_000]
        assert len(rest_refs) > 100 and all(r[1] == 0.0 and r[2] == 0.0 for r in rest_refs), kind
    robot = summary['robots'][0]
    assert summary['trajectory'] == 'none' and math.isnan(robot['tracking_rms_m'])
    assert robot['commands_timed_by_arrival'] > 0
    assert robot['zero_voltage_steps'] == 0 and robot['timeouts'] == 0
