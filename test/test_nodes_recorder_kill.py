"""A recorder killed with SIGKILL mid-run: `evarobot recover` gets back everything but the last ~1 s."""

from __future__ import annotations

from dds_domains import free_domain

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from test_nodes_harness import Nodes, Probe, dds_env

pytest.importorskip('rclpy')

from sensor_msgs.msg import JointState  # noqa: E402

from evarobot_lowlevel.nodes import messages  # noqa: E402
from evarobot_lowlevel.nodes.qos import STEP_QOS  # noqa: E402


def test_sigkilled_recorder_leaves_all_but_the_last_second(tmp_path: Path) -> None:
    domain = free_domain()
    nodes, probe = Nodes(domain, tmp_path), Probe(domain)
    bag = tmp_path / 'rec'
    try:
        recorder = nodes.start('recorder_node', {'bag_path': str(bag), 'use_sim_time': False})
        pub = probe.node.create_publisher(JointState, 'joint_states', STEP_QOS)
        assert probe.spin_until(lambda: pub.get_subscription_count() >= 1, 30), nodes.log('recorder_node')
        probe.spin_until(lambda: False, 0.5)
        sent: list[int] = []
        msg = JointState()
        msg.name = list(messages.JOINT_NAMES)
        start = time.monotonic()
        stamp0 = time.time_ns() // 1_000_000_000 * 1_000_000_000  # the recorder's (wall) clock: stamps on another
        # clock are timed by their arrival
        while time.monotonic() - start < 3.5:  # ~500 Hz for 3.5 s of wall time
            k = len(sent)
            t_ns = stamp0 + k * 2_000_000
            messages.set_stamp(msg.header.stamp, t_ns)
            msg.position, msg.velocity, msg.effort = [k * 1e-3, 0.0], [1.0, 1.0], [0.1, 0.1]
            pub.publish(msg)
            sent.append(t_ns)
            probe.executor.spin_once(timeout_sec=0.0)
            time.sleep(0.002)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait()
        rate_hz = len(sent) / (time.monotonic() - start)
    finally:
        nodes.stop()
        probe.close()
    done = subprocess.run([sys.executable, '-m', 'evarobot_lowlevel', 'recover', str(bag)], capture_output=True,
                          text=True, env=dds_env(domain), timeout=120)
    assert done.returncode == 0, done.stderr
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/joint_states']
        stamps = [t for _, t, _ in reader.messages(connections=conns)]
    assert stamps, 'nothing recovered'
    # A gap-free prefix of what was sent ...
    assert stamps == sent[: len(stamps)]
    # ... missing at most the last second (plus scheduling slack).
    lost_s = (len(sent) - len(stamps)) / rate_hz
    assert lost_s <= 1.0 + 0.3, (len(sent), len(stamps), rate_hz)
