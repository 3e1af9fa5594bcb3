"""Single nodes over DDS (their console scripts, each test on its own domain): timeouts, bad input, parameters."""

from __future__ import annotations

from dds_domains import free_domain

import math
import os
import signal
from pathlib import Path

import pytest

from test_nodes_harness import Nodes, Probe, start_estimating_graph, watch_diagnostics

pytest.importorskip('rclpy')

from geometry_msgs.msg import InertiaStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402
from evarobot_lowlevel.nodes.qos import LATCHED_QOS, SLOW_QOS, STEP_QOS  # noqa: E402

LINE = {'trajectory.kind': 'line', 'trajectory.speed_mps': 1.0, 'disturbance.std_nm': 0.0}


@pytest.fixture
def graph(tmp_path: Path, request):
    """Factory of (Nodes, Probe) on the domain given; both torn down after the test."""
    made = []

    def make(domain_id: int):
        nodes, probe = Nodes(domain_id, tmp_path), Probe(domain_id)
        made.append((nodes, probe))
        return nodes, probe

    yield make
    for nodes, probe in made:
        nodes.stop()
        probe.close()


def _stamped(t_ns: int, v: float, w: float = 0.0) -> TwistStamped:
    msg = TwistStamped()
    messages.set_stamp(msg.header.stamp, t_ns)
    msg.twist.linear.x, msg.twist.angular.z = v, w
    return msg


def _speed_log(probe: Probe) -> dict[int, float]:
    speeds: dict[int, float] = {}
    probe.node.create_subscription(Odometry, 'ground_truth',
                                   lambda m: speeds.__setitem__(messages.ns_of(m.header.stamp),
                                                                m.twist.twist.linear.x), SLOW_QOS)
    return speeds


def _start_plant_controller(nodes: Nodes, probe: Probe, cmd_vel: list[TwistStamped], duration: float):
    """Plant and controller in lockstep; the probe sends `cmd_vel` before the plant starts."""
    params = {**LINE, 'sim.duration_s': duration, 'use_sim_time': True}
    nodes.start('controller_node', params)
    pub = probe.node.create_publisher(TwistStamped, 'cmd_vel', STEP_QOS)
    assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 20), nodes.log('controller_node')
    for msg in cmd_vel:
        pub.publish(msg)
    probe.spin_until(lambda: False, 0.3)
    # The plant starts once the controller and the probe subscribe joint_states.
    nodes.start('plant_node', {**params, 'wait_for_subscribers': 2})
    return pub


def test_stale_cmd_vel_brakes_within_acceleration_limits(graph) -> None:
    """cmd_vel older than cmd_vel_timeout_s (0.5 s) → the robot brakes to zero at <= 2 m/s^2."""
    nodes, probe = graph(free_domain())
    speeds = _speed_log(probe)
    volts: list[float] = []
    _start_plant_controller(nodes, probe, [_stamped(0, 1.0)], duration=1.5)
    probe.node.create_subscription(JointState, 'joint_states', lambda m: None, STEP_QOS)
    probe.node.create_subscription(Float64MultiArray, 'wheel_voltage_cmd', lambda m: volts.append(m.data[0]),
                                   STEP_QOS)
    assert probe.spin_until(lambda: max(speeds, default=0) >= 1_500_000_000, 40), nodes.log('plant_node')
    v = {round(t * 1e-9, 2): s for t, s in speeds.items()}
    assert v[0.4] == pytest.approx(1.0, abs=0.02)  # cmd_vel still fresh: keeps going
    assert 0.3 < v[0.76] < 0.7  # braking, not stopping at once
    assert abs(v[1.5]) < 0.05  # stopped
    assert all(math.isfinite(x) for x in volts)


def test_nan_cmd_vel_is_ignored(graph) -> None:
    """A NaN cmd_vel after a good one is rejected (warned); the robot follows the good one."""
    nodes, probe = graph(free_domain())
    speeds = _speed_log(probe)
    volts: list[float] = []
    _start_plant_controller(nodes, probe, [_stamped(0, 1.0), _stamped(0, math.nan), _stamped(0, 1.0, math.inf)],
                            duration=0.4)
    probe.node.create_subscription(JointState, 'joint_states', lambda m: None, STEP_QOS)
    probe.node.create_subscription(Float64MultiArray, 'wheel_voltage_cmd',
                                   lambda m: volts.extend(m.data[:2]), STEP_QOS)
    assert probe.spin_until(lambda: max(speeds, default=0) >= 400_000_000, 40), nodes.log('plant_node')
    v = {round(t * 1e-9, 2): s for t, s in speeds.items()}
    assert v[0.4] == pytest.approx(1.0, abs=0.02)
    assert all(math.isfinite(x) for x in volts) and min(abs(x) for x in volts) > 0.5
    probe.spin_until(lambda: 'not finite' in nodes.log('controller_node'), 5)
    assert 'not finite' in nodes.log('controller_node')


def test_killed_controller_puts_plant_at_zero_volts(graph) -> None:
    """Async (wall clock): SIGKILL the controller; the plant holds its last command for at most command_timeout_s
    (0.1 s of plant time, which follows wall time), then applies 0 V and stays there.

    The hold is the plant's own count of steps (reported on /diagnostics as timeout_hold_s), so a loaded
    machine delays the check but does not fail it; the applied voltages seen on wheel_voltage must be
    driven before the kill and exactly 0 after it.
    """
    from diagnostic_msgs.msg import DiagnosticArray

    nodes, probe = graph(free_domain())
    params = {**LINE, 'sim.duration_s': 60.0, 'use_sim_time': False}
    applied: list[tuple[float, ...]] = []
    cmds: list[tuple[float, ...]] = []
    diags: list[dict[str, str]] = []
    probe.node.create_subscription(Float64MultiArray, 'wheel_voltage', lambda m: applied.append(tuple(m.data)),
                                   STEP_QOS)
    probe.node.create_subscription(Float64MultiArray, 'wheel_voltage_cmd', lambda m: cmds.append(tuple(m.data)),
                                   STEP_QOS)
    probe.node.create_subscription(
        DiagnosticArray, '/diagnostics', lambda m: diags.extend(
            {kv.key: kv.value for kv in st.values} for st in m.status if st.name == '/plant'),
        SLOW_QOS)
    ctrl = nodes.start('controller_node', {**params, 'sync_cmd_vel': False})
    nodes.start('trajectory_node', params)
    nodes.start('plant_node', {**params, 'mode': 'async', 'wait_for_subscribers': 2})
    assert probe.spin_until(lambda: len(cmds) > 500 and len(applied) > 500, 40), nodes.log('plant_node')
    assert max(abs(a[0]) for a in applied[-100:]) > 0.5  # driven before the kill
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait()
    n_applied = len(applied)
    # 0 V, and a diagnostics message published after it (1 Hz), then some more steps all at 0 V.
    assert probe.spin_until(lambda: applied[-1] == (0.0, 0.0) and diags and diags[-1]['timeout_hold_s'] != 'nan'
                            and len(applied) - _last_nonzero(applied) > 300, 30), (applied[-3:], diags[-1:])
    hold_s = float(diags[-1]['timeout_hold_s'])
    assert 0.0 < hold_s <= 0.1 + 1e-9, hold_s  # the last command applied for at most command_timeout_s
    last = _last_nonzero(applied)
    assert last >= n_applied - 2000  # the switch to 0 V came after the kill (not a stall before it)
    assert all(a == (0.0, 0.0) for a in applied[last + 1:])


def _last_nonzero(applied: list[tuple[float, ...]]) -> int:
    """Index of the last applied voltage pair that is not (0, 0); -1 if none."""
    for i in range(len(applied) - 1, -1, -1):
        if applied[i] != (0.0, 0.0):
            return i
    return -1


def test_out_of_range_parameter_refused_with_reason(graph) -> None:
    """Out of range or not changeable at run time → refused with the reason; a valid payload is applied."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    nodes, probe = graph(free_domain())
    nodes.start('plant_node', {'autostart': False})
    inertia: list[float] = []
    probe.node.create_subscription(InertiaStamped, 'plant/true_inertia', lambda m: inertia.append(m.inertia.m),
                                   LATCHED_QOS)
    client = probe.node.create_client(SetParameters, '/plant/set_parameters')
    assert probe.spin_until(lambda: client.service_is_ready(), 20), nodes.log('plant_node')

    def set_double(name: str, value: float):
        req = SetParameters.Request(parameters=[Parameter(
            name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
        future = client.call_async(req)
        assert probe.spin_until(future.done, 10)
        return future.result().results[0]

    bad = set_double('payload.mass_kg', 500.0)
    assert not bad.successful and 'payload.mass_kg' in bad.reason
    fixed = set_double('motor.gear_ratio', 20.0)
    assert not fixed.successful and 'read-only' in fixed.reason  # declared read_only: rclpy refuses it
    bad_com = set_double('payload.com_x_m', math.nan)
    assert not bad_com.successful and bad_com.reason
    good = set_double('payload.mass_kg', 10.0)
    assert good.successful
    assert probe.spin_until(lambda: inertia and inertia[-1] == pytest.approx(23.402), 10), inertia


def test_payload_change_tracked_by_estimator(graph) -> None:
    """Payload 0 → 10 kg at run time: the estimate is within 1 kg of 10 kg within 10 s of plant time.

    The change comes once the 0 kg estimate has settled (>= 18 s): the change test weighs the new data
    against the old estimate's uncertainty, and with the change at 5 s (old estimate +-1 kg) it was
    still at 7.3 kg 10 s later (docs/studies/robust.md: payload changes).
    """
    from rclpy.parameter import Parameter

    nodes, probe = graph(free_domain())
    params = {'sim.duration_s': 45.0, 'use_sim_time': True}
    stamps, est, truth = start_estimating_graph(nodes, probe, params)
    diagnostics = watch_diagnostics(probe)
    # Change at 18 s, once the 0 kg estimate has settled, and estimates reach the probe (under load its
    # subscription may match late).
    assert probe.spin_until(lambda: stamps and stamps[-1] >= 18_000_000_000 and est and est[0][0] < stamps[-1],
                            300), nodes.log('plant_node')
    change_ns = stamps[-1]
    from rcl_interfaces.srv import SetParameters

    client = probe.node.create_client(SetParameters, '/plant/set_parameters')
    assert probe.spin_until(lambda: client.service_is_ready(), 10)
    future = client.call_async(SetParameters.Request(
        parameters=[Parameter('payload.mass_kg', value=10.0).to_parameter_msg()]))
    assert probe.spin_until(future.done, 10) and future.result().results[0].successful
    # The plant takes the change at the step it is on when the request arrives (later than change_ns
    # when lockstep runs faster than real time): time it by plant/true_inertia's stamp.
    assert probe.spin_until(lambda: any(m > 20.0 for _, m in truth), 30), truth
    change_ns = next(t for t, m in truth if m > 20.0)
    assert probe.spin_until(lambda: stamps and stamps[-1] >= change_ns + 10_000_000_000, 300)
    before = [m for t, m in est if t < change_ns]
    after = [m for t, m in est if change_ns + 9_000_000_000 <= t <= change_ns + 10_000_000_000]
    assert abs(before[-1]) < 3.0
    course = [(round((t - change_ns) / 1e9, 2), round(m, 2)) for t, m in est if t >= change_ns - 1_000_000_000][::25]
    if not (after and all(abs(m - 10.0) < 1.0 for m in after)):  # pytest.fail: the figures end the report
        pytest.fail(f'change at {change_ns / 1e9:.3f} s; (s after it, kg) every 0.5 s: {course}; '
                    f'input: {_input_figures(diagnostics)}')
    # The offline simulator with the same seed and the change at the live change's stamp estimates nearly the
    # same: within 0.05 kg on a quiet machine; 0.32 kg apart once beside a compile on the other core, the
    # live input then not quite the offline one (docs/studies/live_payload_change.md).
    from evarobot_lowlevel.sim.params import load_scenario
    from evarobot_lowlevel.sim.run import simulate

    end_s = (change_ns + 10_000_000_000) / 1e9
    log = simulate(load_scenario(None, {'sim.duration_s': end_s, 'payload.changes': f'{change_ns / 1e9!r}:10'}))
    live_at_end = next(m for t, m in est if t >= change_ns + 10_000_000_000)
    # One line for bench/bench_live_change.py (pytest -s), which reports these over many runs.
    print(f'\nlive change: at {change_ns / 1e9:.3f} s; 9-10 s after {min(after):.4f}..{max(after):.4f} kg; '
          f'live {live_at_end:.4f} kg, offline {log.estimates.payload_kg[-1]:.4f} kg; '
          f'reference_late {diagnostics.get("estimator", {}).get("reference_late", "?")}', flush=True)
    if abs(live_at_end - log.estimates.payload_kg[-1]) >= 0.5:
        pytest.fail(f'live {live_at_end:.3f} kg, offline {log.estimates.payload_kg[-1]:.3f} kg; {course}; '
                    f'input: {_input_figures(diagnostics)}')


def _input_figures(diagnostics: dict[str, dict[str, str]]) -> dict[str, str]:
    """What a failing live estimate says about its input: the counts of lost, missing, late and timed-out."""
    words = ('lost', 'missing', 'late', 'timeout', 'timed', 'changes', 'rejected', 'candidate', 'stale', 'samples',
             'silences', 'zero_voltage')
    figures = {f'{node}.{key}': value for node, values in diagnostics.items() for key, value in values.items()
               if any(word in key for word in words)}
    figures['load_average_1min'] = f'{os.getloadavg()[0]:.2f}'  # other processes on the machine
    return figures


def test_estimator_that_falls_behind_says_what_it_lost(graph) -> None:
    """The estimator stopped (SIGSTOP) for 6 s of plant time while the lockstep plant runs on: the plant's
    history no longer holds what it missed, and the estimator says so (/diagnostics lost_<topic>, a WARN
    naming the topic, a logged error). Every joint_states sample is either used or counted missing by its
    stamp, and the estimates stay finite.

    Before, its KEEP_LAST subscriptions overwrote what it had not read yet and nothing said so (a third
    of 13 s of joint_states lost with the process starved of CPU, nodes/input_loss.py).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from evarobot_lowlevel.interfaces import contract

    nodes, probe = graph(free_domain())
    diags: list[dict] = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.extend(
        {'stamp_ns': messages.ns_of(m.header.stamp), 'level': s.level, 'message': s.message,
         **{kv.key: kv.value for kv in s.values}} for s in m.status if s.name == contract.DIAGNOSTIC_NAME),
        SLOW_QOS)
    plant_ns: list[int] = []  # the plant's progress, from odom (50 Hz of plant time)
    probe.node.create_subscription(Odometry, 'odom', lambda m: plant_ns.append(messages.ns_of(m.header.stamp)),
                                   SLOW_QOS)
    duration_s = 20.0
    stamps, est, _ = start_estimating_graph(nodes, probe, {'sim.duration_s': duration_s, 'use_sim_time': True})
    assert probe.spin_until(lambda: stamps and stamps[-1] >= 2_000_000_000 and diags and plant_ns, 300), \
        nodes.log('plant_node')
    assert diags[-1]['lost_joint_states'] == '0', diags[-1]
    timed_by_arrival = diags[-1]['cmd_vel_timed_by_arrival']
    estimator = nodes.procs['estimator_node']
    estimator.send_signal(signal.SIGSTOP)
    try:  # stopped while the plant takes 6000 steps, three times its joint_states history
        stop_ns = plant_ns[-1]
        assert probe.spin_until(lambda: plant_ns[-1] >= stop_ns + 6_000_000_000, 120)
    finally:
        estimator.send_signal(signal.SIGCONT)
    end_ns = int(duration_s * 1e9)

    def cut_off() -> bool:
        return 'the input of estimator is cut off' in nodes.log('estimator_node')

    assert probe.spin_until(lambda: diags[-1]['stamp_ns'] >= end_ns or cut_off(), 300), diags[-1]
    if diags[-1]['stamp_ns'] < end_ns:
        # docs/known_limits.md: a process stopped for seconds can lose its DDS input for good (in about 1 of 6
        # rounds); the estimator says so, and that is all this run can check.
        pytest.xfail('the stopped estimator lost its DDS input for good and said so (known limit)')
    # The same loss when the plant ends before the estimator's wall-time silence check fires: its /clock
    # still comes to the end, its joint_states do not, and its sample count stands still for the last 3 s.
    tail = {d['samples'] for d in diags if d['stamp_ns'] >= end_ns - 3_000_000_000}
    if len(tail) == 1 and int(diags[-1]['samples']) + int(diags[-1]['rejected']) \
            + int(diags[-1]['joint_states_missing']) < end_ns // 1_000_000 + 1:
        pytest.xfail('the stopped estimator lost its joint_states for good before the plant ended (known limit)')
    final = diags[-1]
    counts = {k: final[k] for k in ('joint_states_first_stamp_ns', 'samples', 'rejected', 'joint_states_missing',
                                    'lost_joint_states', 'reference_late', 'cmd_vel_timed_by_arrival')}
    print(f'\nfalls behind: {counts}', flush=True)  # one line for bench/bench_live_change.py (pytest -s)
    lost = int(final['lost_joint_states'])
    assert lost > 0 and final['level'] == DiagnosticStatus.WARN, final
    assert 'messages lost' in final['message'] and 'joint_states' in final['message'], final['message']
    # Every sample from the first one read is used or counted missing by the stamps; lost_joint_states is that
    # count (the nodes no longer use DDS's message_lost event, whose handling can deadlock: nodes/input_loss.py).
    # The first read need not be step 0's: the plant starts on its writer's subscriber count, and a reader that
    # matches the writer after that never gets the samples before.
    missing = int(final['joint_states_missing'])
    first_ns = int(final['joint_states_first_stamp_ns'])
    assert 0 <= first_ns < stop_ns, counts
    assert int(final['samples']) + int(final['rejected']) + missing == (end_ns - first_ns) // 1_000_000 + 1, counts
    assert 0 < lost == missing and 'missing by their stamps' in final['message'], final
    log = nodes.log('estimator_node')
    assert 'joint_states: ' in log and 'messages lost before they reached estimator' in log, log
    # After the stall the backlog it reads is seconds behind the plant: cmd_vel stamps are judged against the
    # clock and against the joint_states being read, so the backlog is paired by stamp.
    # The backlog's joint_states come ahead of its cmd_vel: each sample waits for its own (reference_wait_s
    # of free time, nodes/free_time.py; a wait on wall time paired 1110 late in a loaded CI run). The wait
    # outlasts a DDS repair (the writer's heartbeat, 3 s): at 0.5 s, 1149 were left out in one of four runs
    # beside two busy loops. With the old 200-sample wait, 618 samples were paired with cmd_vel up to 0.74 s old,
    # and a 2 -> 8 kg change after such a stall went unseen for over 10 s.
    assert final['reference_late'] == '0', final
    # The first cmd_vel after the hole can come before the clock or the joint_states read have caught up:
    # those few are timed by arrival (1 in 3 runs on a quiet machine, 2 on a loaded one).
    assert int(final['cmd_vel_timed_by_arrival']) <= int(timed_by_arrival) + 5, final
    # The backlog brings cmd_vel ahead of joint_states within moments: not a silence of joint_states.
    assert final['joint_states_silences'] == '0' and 'no joint_states for' not in log, final
    assert est and all(math.isfinite(m) for _, m in est)

