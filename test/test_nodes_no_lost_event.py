"""No node of the package subscribes DDS's message_lost event (its Fast DDS handling can deadlock with a
shared-memory thread, nodes/input_loss.py); losses are counted from stamps instead."""

from __future__ import annotations

from dds_domains import free_domain

import pytest

pytest.importorskip('rclpy')

from evarobot_lowlevel.nodes.input_loss import StampGaps  # noqa: E402


def test_no_subscription_of_the_graph_has_event_handlers(tmp_path):
    import rclpy

    from evarobot_lowlevel.nodes.controller_node import ControllerNode
    from evarobot_lowlevel.nodes.estimator_node import EstimatorNode
    from evarobot_lowlevel.nodes.plant_node import PlantNode
    from evarobot_lowlevel.nodes.recorder_node import RecorderNode
    from evarobot_lowlevel.nodes.trajectory_node import TrajectoryNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=free_domain())
    nodes = []
    try:
        from rclpy.parameter import Parameter

        nodes = [cls(context=context) for cls in (ControllerNode, EstimatorNode, PlantNode, TrajectoryNode)]
        nodes.append(RecorderNode(context=context, parameter_overrides=[
            Parameter('bag_path', value=str(tmp_path / 'bag'))]))
        from rclpy.event_handler import QoSSubscriptionEventType

        lost = QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST
        subscriptions = [(n.get_name(), s.topic_name, [h.event_type for h in s.event_handlers])
                         for n in nodes for s in n.subscriptions]
        assert len(subscriptions) >= 20, subscriptions
        # rclpy's default handlers (incompatible QoS and type) stay; no message_lost one anywhere.
        assert any(types for _, _, types in subscriptions), subscriptions
        assert [s for s in subscriptions if lost in s[2]] == []
    finally:
        for n in nodes:
            getattr(n, 'close', lambda: None)()
            n.destroy_node()
        rclpy.shutdown(context=context)


@pytest.mark.parametrize('holes, jitter_ns, expected', [
    ((), 0, 0), ((5,), 0, 1), ((5, 50, 51, 52), 0, 4), ((3, 30), 200_000, 2), ((), 200_000, 0),
])
def test_stamp_gaps_count_missing_samples(holes, jitter_ns, expected):
    """A 1 kHz stream with the samples `holes` removed and stamps jittered by +-jitter_ns."""
    import random

    rng = random.Random(7)
    gaps = StampGaps()
    stamps = [k * 1_000_000 + rng.randint(-jitter_ns, jitter_ns) for k in range(2000) if k not in holes]
    assert sum(gaps.missing(t) for t in stamps[:1000]) == sum(h < 1000 - StampGaps.WINDOW for h in holes)
    assert sum(gaps.missing(t) for t in stamps[1000:]) + gaps.flush() == expected - sum(
        h < 1000 - StampGaps.WINDOW for h in holes)


@pytest.mark.timeout(10)
@pytest.mark.parametrize('holes', [(), (300,), (300, 301, 1500)])
def test_a_second_publisher_on_the_stream_reads_as_no_loss(holes):
    """A forger's samples interleaved with a 1 kHz stream: half a period after the latest (the attack test's),
    or echoing its own stamps up to 5 periods ahead. Only the stream's own holes count."""
    import random

    rng = random.Random(3)
    gaps, latest, lost = StampGaps(), 0, 0
    for k in range(2000):
        if k not in holes:
            latest = max(latest, k * 1_000_000)
            lost += gaps.missing(k * 1_000_000)
        if 100 < k < 250 or 1000 < k < 1400:  # the holes are outside: a forged sample may fill one
            forged = latest + 500_000 + 1_000_000 * rng.randint(0, 5) if rng.random() < 0.5 else latest + 500_000
            lost += gaps.missing(forged)
    assert lost + gaps.flush() == len(holes)


@pytest.mark.timeout(10)
def test_a_jump_of_the_stream_counts_what_it_skipped_and_a_far_stranger_counts_nothing():
    """The reader fell behind: 3000 samples dropped at once; a stranger stamps 1 h ahead beside the stream."""
    gaps = StampGaps()
    stamps = [k * 1_000_000 for k in range(500)] + [k * 1_000_000 for k in range(3500, 4000)]
    assert sum(gaps.missing(t) for t in stamps) + gaps.flush() == 3000
    gaps = StampGaps()
    lost = 0
    for k in range(2000):
        lost += gaps.missing(k * 1_000_000)
        if k > 100 and k % 3 == 0:
            lost += gaps.missing(3600 * 10**9 + k * 1_000_000)
    assert lost + gaps.flush() == 0


def _stranger_ahead(gaps: StampGaps, paused: bool) -> int:
    """A 1 kHz stream that stalls while a stranger publishes 40 samples on the grid 300 periods ahead of it
    (what a jump of the stream looks like), then goes on with a 10-sample hole of its own. With `paused` the
    count is paused during the stranger (as the recorder does while the topic has two publishers)."""
    lost = sum(gaps.missing(k * 1_000_000) for k in range(500))
    if paused:
        gaps.pause()
    lost += sum(gaps.missing((800 + j) * 1_000_000) for j in range(40))
    if paused:
        gaps.resume()
    lost += sum(gaps.missing(k * 1_000_000) for k in range(500, 3000) if not 2000 <= k < 2010)
    return lost + gaps.flush()


@pytest.mark.timeout(10)
def test_a_stranger_stamping_ahead_counts_nothing_while_the_count_is_paused():
    """Why the recorder pauses: unpaused, the stranger's samples read as a jump of 300 lost; paused, only
    the stream's own 10-sample hole after the stranger has gone counts."""
    assert _stranger_ahead(StampGaps(), paused=False) >= 300
    assert _stranger_ahead(StampGaps(), paused=True) == 10


@pytest.mark.timeout(120)
def test_the_recorder_pauses_its_count_while_joint_states_has_two_publishers(tmp_path):
    """A real recorder node; the probe publishes joint_states as a plant would, then beside it as a stranger
    stamping 300 periods ahead while the stream stalls. The recorder reports the pause (WARN), counts
    nothing of the stranger's, and after it has gone counts the stream's own 10-sample hole."""
    import signal
    import time

    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from evarobot_lowlevel.nodes import messages
    from evarobot_lowlevel.nodes.qos import SLOW_QOS, STEP_QOS
    from test_nodes_harness import Nodes, Probe

    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    statuses: list[tuple[int, str, str]] = []
    probe.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: statuses.extend(
        (s.level[0] if isinstance(s.level, bytes) else s.level, s.message,
         {v.key: v.value for v in s.values}.get('loss_count_paused_on', '')) for s in m.status
        if 'recorder' in s.name), SLOW_QOS)
    try:
        nodes.start('recorder_node', {'bag_path': str(tmp_path / 'bag')})
        stream = probe.node.create_publisher(JointState, 'joint_states', STEP_QOS)
        assert probe.spin_until(lambda: stream.get_subscription_count() > 0, 60), nodes.log('recorder_node')

        def send(publisher, t_ns: int) -> None:
            msg = JointState()
            messages.set_stamp(msg.header.stamp, t_ns)
            msg.name = list(messages.JOINT_NAMES)
            msg.position, msg.velocity, msg.effort = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
            publisher.publish(msg)
            time.sleep(0.0003)

        def stream_from(first: int, last: int, skip: range = range(0)) -> None:
            for k in range(first, last):
                if k not in skip:
                    send(stream, k * 1_000_000)
                if k % 50 == 0:
                    probe.executor.spin_once(timeout_sec=0)

        stream_from(1, 500)
        forger = probe.node.create_publisher(JointState, 'joint_states', STEP_QOS)
        assert probe.spin_until(lambda: any(p for _, _, p in statuses[-1:]), 10), statuses[-3:]
        assert statuses[-1][0] == 1 and 'paused' in statuses[-1][1], statuses[-1]  # WARN
        for j in range(40):
            send(forger, (800 + j) * 1_000_000)
        stream_from(500, 1500)
        probe.node.destroy_publisher(forger)
        end = time.monotonic() + 2.0  # the recorder counts again 0.5 s after one publisher is left
        k = 1500
        while time.monotonic() < end:
            stream_from(k, k + 100)
            k += 100
        assert not statuses[-1][2], statuses[-1]
        stream_from(k, k + 2000, skip=range(k + 1000, k + 1010))
        probe.spin_until(lambda: False, 1.0)
        recorder = nodes.procs['recorder_node']
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=20)
        log = nodes.log('recorder_node')
        assert 'joint_states: 2 publishers' in log and ', 10 LOST before recording' in log, log[-2000:]
    finally:
        nodes.stop()
        probe.close()
