"""The recorder keeps a 10 kHz burst of cmd_vel for 2 s complete, and says how much it lost (nothing)."""

from __future__ import annotations

from dds_domains import free_domain

import signal
import time
from pathlib import Path

import pytest
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader

from test_nodes_harness import Nodes, Probe

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from evarobot_lowlevel.bag.reader import read_bag  # noqa: E402
from evarobot_lowlevel.nodes import messages  # noqa: E402
from evarobot_lowlevel.nodes.qos import SLOW_QOS  # noqa: E402

# The burst's publisher keeps everything it sent until the recorder acknowledged it (a reliable writer that
# may drop unacknowledged samples would lose them on its own side, where no recorder can help).
BURST_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=25000, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)


def test_10_khz_burst_for_2_s_loses_nothing(tmp_path: Path) -> None:
    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    bag = tmp_path / 'burst'
    diags: list[str] = []
    try:
        recorder = nodes.start('recorder_node', {'bag_path': str(bag), 'use_sim_time': False})
        probe.node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: diags.extend(
            s.message for s in m.status if 'recorder' in s.name), SLOW_QOS)
        pub = probe.node.create_publisher(TwistStamped, 'cmd_vel', BURST_QOS)
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 30), nodes.log('recorder_node')
        probe.spin_until(lambda: False, 0.5)
        msg = TwistStamped()
        raw = []
        for k in range(20_000):  # serialized beforehand: plain rclpy publish() is too slow for 10 kHz here
            messages.set_stamp(msg.header.stamp, 1_000_000_000 + k * 100_000)
            msg.twist.linear.x = float(k)
            raw.append(serialize_message(msg))
        sent = 0
        start = time.monotonic()
        while sent < 20_000:  # 10 kHz for 2 s, paced by wall time
            due = int((time.monotonic() - start) * 10_000) + 1
            while sent < min(due, 20_000):
                pub.publish(raw[sent])
                sent += 1
            probe.executor.spin_once(timeout_sec=0.0)
        burst_s = time.monotonic() - start
        def done() -> bool:  # the recorder says it has the whole burst (its own /diagnostics count too), or a loss
            return any(int(d.split()[0]) >= 20_000 or 'none lost' not in d for d in diags)

        assert probe.spin_until(done, 30), (diags[-3:], nodes.log('recorder_node'))
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
    finally:
        nodes.stop()
        probe.close()
    assert burst_s < 2.6, burst_s  # it was a burst
    cmd = read_bag(bag, ['/cmd_vel']).topics['/cmd_vel']
    assert cmd.count == 20_000, (cmd.count, diags[-3:])
    assert sorted(cmd.cols['v'].tolist()) == [float(k) for k in range(20_000)]
    assert any('none lost' in d for d in diags)
    files = [p for p in bag.iterdir() if p.suffix == '.mcap']
    assert len(files) == 1  # one storage file, as `ros2 bag record` writes
    with open(files[0], 'rb') as fh:  # chunk and data-section CRCs, checked by the official reader
        assert sum(type(r).__name__ == 'Message' for r in StreamReader(fh, validate_crcs=True).records) >= 20_000
    with open(files[0], 'rb') as fh:
        records = list(StreamReader(fh, emit_chunks=True).records)
    chunks = [r for r in records if type(r).__name__ == 'Chunk']
    assert chunks and all(c.uncompressed_crc for c in chunks)
    assert next(r for r in records if type(r).__name__ == 'DataEnd').data_section_crc
    with AnyReader([bag]) as reader:  # rosbags reads it too
        assert sum(c.msgcount for c in reader.connections if c.topic == '/cmd_vel') == 20_000
