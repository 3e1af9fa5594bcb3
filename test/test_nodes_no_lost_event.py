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
